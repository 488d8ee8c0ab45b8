"""ROS 2 recordings against a third-party implementation, the `rosbags`
package.

- A recording `ssr export-bag` writes opens with `rosbags`, and its
  messages decode, by the recording's own message definitions, to the
  types, sizes and calibration of the episode.
- A recording `rosbags` writes the way a RealSense rig records it (bgr8
  colour, 32FC1 depth in metres, camera poses through a chain of static
  transforms, several frames at 30 Hz with skew between the cameras)
  decides as the episode folder does.

Run with SSR_BIN pointing at the `ssr` program (CI: target/release/ssr).
"""

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

SSR = os.environ.get("SSR_BIN", "target/release/ssr")
ROOT = Path(__file__).resolve().parents[2]


def ssr(*args):
    out = subprocess.run([SSR, *map(str, args)], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return out.stdout


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """An unseen-colour test episode and the recording export-bag makes of it."""
    out = tmp_path_factory.mktemp("eps")
    ssr("generate", "--split", "unseen", "--partition", "test", "--episodes", "1", "--out", out / "eps")
    (folder,) = [p for p in (out / "eps").iterdir() if p.is_dir()]
    bag = out / "ep.mcap"
    ssr("export-bag", "--episode", folder, "--out", bag)
    return folder, bag


def read_all(bag):
    """topic -> (type, message) of the last message on each topic."""
    seen = {}
    with AnyReader([bag]) as reader:
        for conn, _, raw in reader.messages():
            seen[conn.topic] = (conn.msgtype, reader.deserialize(raw, conn.msgtype))
    return seen


def test_an_exported_recording_opens_with_rosbags(exported):
    folder, bag = exported
    meta = json.loads((folder / "episode.json").read_text())
    seen = read_all(bag)
    assert seen["/tf_static"][0] == "tf2_msgs/msg/TFMessage"
    assert seen["/ssr/instruction"] == ("std_msgs/msg/String", seen["/ssr/instruction"][1])
    assert seen["/ssr/instruction"][1].data == meta["instruction"]
    frames = {t.child_frame_id: t for t in seen["/tf_static"][1].transforms}
    assert len(meta["cameras"]) == 3
    for cam in meta["cameras"]:
        name, (h, w) = cam["dir"], cam["image_size"]
        (ct, c), (dt, d), (it, i) = (
            seen[f"/{name}/color/image_raw"],
            seen[f"/{name}/aligned_depth_to_color/image_raw"],
            seen[f"/{name}/color/camera_info"],
        )
        assert ct == dt == "sensor_msgs/msg/Image" and it == "sensor_msgs/msg/CameraInfo"
        assert (c.height, c.width, c.encoding, c.step, len(c.data)) == (h, w, "rgb8", 3 * w, 3 * h * w)
        assert (d.height, d.width, d.encoding, d.step, len(d.data)) == (h, w, "16UC1", 2 * w, 2 * h * w)
        assert c.header.frame_id == d.header.frame_id == f"{name}_color_optical_frame"
        assert (i.height, i.width) == (h, w)
        np.testing.assert_allclose(i.k.reshape(3, 3), cam["intrinsics"])
        t = frames[f"{name}_color_optical_frame"]
        assert t.header.frame_id == "base_link"
        tr, q = t.transform.translation, t.transform.rotation
        np.testing.assert_allclose([tr.x, tr.y, tr.z], cam["position"], atol=1e-12)
        got, want = np.array([q.x, q.y, q.z, q.w]), np.array(cam["rotation"])
        # q and -q are one rotation.
        assert min(np.abs(got - want).max(), np.abs(got + want).max()) < 1e-12
        depth_mm = np.frombuffer(bytes(d.data), "<u2")
        assert 0 < np.count_nonzero(depth_mm) and depth_mm.max() < 10_000


def test_compressed_chunks_open_with_rosbags(exported, tmp_path):
    folder, bag = exported
    plain = read_all(bag)
    for compression in ("zstd", "lz4"):
        packed = tmp_path / f"{compression}.mcap"
        ssr("export-bag", "--episode", folder, "--out", packed, "--compression", compression)
        assert packed.stat().st_size < bag.stat().st_size
        seen = read_all(packed)
        assert seen.keys() == plain.keys()
        for topic in seen:
            a, b = seen[topic][1], plain[topic][1]
            if hasattr(a, "data") and not isinstance(a.data, str):
                assert bytes(a.data) == bytes(b.data), topic


def quat_mul(a, b):
    x1, y1, z1, w1 = a
    x2, y2, z2, w2 = b
    return np.array([
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
    ])


def quat_conj(q):
    return np.array([-q[0], -q[1], -q[2], q[3]])


def rotate(q, v):
    return quat_mul(quat_mul(q, np.array([*v, 0.0])), quat_conj(q))[:3]


def test_a_recording_rosbags_writes_decides_as_the_folder(exported, tmp_path):
    folder, bag = exported
    seen = read_all(bag)
    ts = get_typestore(Stores.ROS2_HUMBLE)
    Image = ts.types["sensor_msgs/msg/Image"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    TFMessage = ts.types["tf2_msgs/msg/TFMessage"]
    TransformStamped = ts.types["geometry_msgs/msg/TransformStamped"]
    Transform = ts.types["geometry_msgs/msg/Transform"]
    Vector3 = ts.types["geometry_msgs/msg/Vector3"]
    Quaternion = ts.types["geometry_msgs/msg/Quaternion"]
    String = ts.types["std_msgs/msg/String"]

    def stamp(ns):
        return Time(sec=ns // 10**9, nanosec=ns % 10**9)

    def transform(parent, child, t, q, ns):
        return TransformStamped(
            header=Header(stamp=stamp(ns), frame_id=parent),
            child_frame_id=child,
            transform=Transform(
                translation=Vector3(x=t[0], y=t[1], z=t[2]),
                rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]),
            ),
        )

    start = 1_767_225_600 * 10**9
    # A chain as the RealSense driver publishes it: base_link -> NAME_link
    # (some mount pose) -> NAME_color_optical_frame, composed to the pose
    # the episode states.
    mount_q = np.array([0.0, 0.0, np.sin(0.35), np.cos(0.35)])
    mount_t = np.array([0.1, -0.2, 0.3])
    transforms = []
    for tr in seen["/tf_static"][1].transforms:
        name = tr.child_frame_id.removesuffix("_color_optical_frame")
        t = tr.transform.translation
        q = tr.transform.rotation
        world_t, world_q = np.array([t.x, t.y, t.z]), np.array([q.x, q.y, q.z, q.w])
        # optical in link = mount^-1 * optical in base.
        rel_q = quat_mul(quat_conj(mount_q), world_q)
        rel_t = rotate(quat_conj(mount_q), world_t - mount_t)
        transforms.append(transform("base_link", f"{name}_link", mount_t, mount_q, start))
        transforms.append(transform(f"{name}_link", tr.child_frame_id, rel_t, rel_q, start))

    out = tmp_path / "rig"
    writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    with writer:
        conns = {}

        def write(topic, msgtype, msg, ns):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msgtype, typestore=ts)
            writer.write(conns[topic], ns, ts.serialize_cdr(msg, msgtype))

        write("/tf_static", "tf2_msgs/msg/TFMessage", TFMessage(transforms=transforms), start)
        write("/ssr/instruction", "std_msgs/msg/String", String(data=seen["/ssr/instruction"][1].data), start)
        names = sorted({t.child_frame_id.removesuffix("_color_optical_frame") for t in seen["/tf_static"][1].transforms})
        # Three frames at 30 Hz; the cameras 4 ms apart. The last frame's
        # pixels are the episode's, the earlier frames are blank.
        for k in range(3):
            for j, name in enumerate(names):
                ns = start + k * 33_333_333 + j * 4_000_000
                color = seen[f"/{name}/color/image_raw"][1]
                depth = seen[f"/{name}/aligned_depth_to_color/image_raw"][1]
                h, w = color.height, color.width
                rgb = np.frombuffer(bytes(color.data), np.uint8).reshape(h, w, 3)
                mm = np.frombuffer(bytes(depth.data), "<u2").reshape(h, w)
                if k < 2:
                    rgb, mm = np.zeros_like(rgb), np.zeros_like(mm)
                metres = np.where(mm > 0, mm.astype(np.float32) / np.float32(1000.0), np.float32("nan"))
                frame = f"{name}_color_optical_frame"
                info = seen[f"/{name}/color/camera_info"][1]
                info.header = Header(stamp=stamp(ns), frame_id=frame)
                write(f"/{name}/color/camera_info", "sensor_msgs/msg/CameraInfo", info, ns)
                write(f"/{name}/color/image_raw", "sensor_msgs/msg/Image", Image(
                    header=Header(stamp=stamp(ns), frame_id=frame), height=h, width=w,
                    encoding="bgr8", is_bigendian=0, step=3 * w,
                    data=np.ascontiguousarray(rgb[:, :, ::-1]).reshape(-1)), ns)
                write(f"/{name}/aligned_depth_to_color/image_raw", "sensor_msgs/msg/Image", Image(
                    header=Header(stamp=stamp(ns + 1_000_000), frame_id=frame), height=h, width=w,
                    encoding="32FC1", is_bigendian=0, step=4 * w,
                    data=metres.astype("<f4").view(np.uint8).reshape(-1)), ns + 1_000_000)

    recording = out / "rig.mcap"
    from_dir = json.loads(ssr("predict", "--cpu", "--json", "--episode", folder))
    from_rig = json.loads(ssr("predict", "--cpu", "--json", "--bag", recording))
    for key in ("pick", "place"):
        np.testing.assert_allclose(from_rig[key]["position"], from_dir[key]["position"], atol=1e-6)
    assert from_rig["objects"] == from_dir["objects"]
    # The first frame set (blank) is read at --time 0.02: no object is found.
    early = subprocess.run(
        [SSR, "predict", "--cpu", "--json", "--bag", recording, "--time", "0.02"],
        cwd=ROOT, capture_output=True, text=True,
    )
    assert early.returncode != 0
    assert "refused" in early.stdout or "refused" in early.stderr
