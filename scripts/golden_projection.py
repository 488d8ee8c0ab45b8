#!/usr/bin/env python3
"""Golden projection table for the Ravens camera rig (pure Python, no deps).

Projects world points into the three RealSense D415 agent cameras and the
oracle camera of Ravens / CLIPort with the reference formulas:

* rotation matrix from the xyzw quaternions that PyBullet's
  getQuaternionFromEuler returns for the Euler poses of
  ravens/tasks/cameras.py (values as PyBullet prints them, 9 decimals), via
  the standard quaternion -> matrix formula of p.getMatrixFromQuaternion;
* camera-frame point p_c = R^T (p_w - t); col = fx x/z + cx, row = fy y/z + cy,
  depth = z (pinhole of the external episode format, OpenCV axes).

The quaternions are the reference's own numbers, independent of the Rust
Euler-to-quaternion code under test.

Regenerate the fixture with:
    python3 scripts/golden_projection.py > crates/ssr-geometry/tests/data/projection_golden.json
"""

import json

CAMERAS = {
    # name: (position, quaternion xyzw, fx, fy, cx, cy)
    "front": ((1.0, 0.0, 0.75), (0.653281482, 0.653281482, -0.27059805, -0.27059805), 450.0, 450.0, 320.0, 240.0),
    "left": ((0.0, 0.5, 0.75), (-0.359604797, 0.868162779, -0.31598541, 0.130885442), 450.0, 450.0, 320.0, 240.0),
    "right": ((0.0, -0.5, 0.75), (-0.868162779, 0.359604797, -0.130885442, 0.31598541), 450.0, 450.0, 320.0, 240.0),
    "oracle": ((0.5, 0.0, 1000.0), (0.707106781, 0.707106781, 0.0, 0.0), 63e4, 63e4, 320.0, 240.0),
}

POINTS = [
    (0.5, 0.0, 0.0),
    (0.25, -0.5, 0.0),
    (0.75, 0.5, 0.0),
    (0.25, 0.5, 0.0),
    (0.75, -0.5, 0.0),
    (0.5, 0.0, 0.04),
    (0.62, -0.17, 0.02),
    (0.33, 0.41, 0.11),
]


def matrix_from_quaternion(q):
    x, y, z, w = q
    n = (x * x + y * y + z * z + w * w) ** 0.5
    x, y, z, w = x / n, y / n, z / n, w / n
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def project(camera, p):
    t, q, fx, fy, cx, cy = camera
    r = matrix_from_quaternion(q)
    d = [p[i] - t[i] for i in range(3)]
    pc = [sum(r[k][i] * d[k] for k in range(3)) for i in range(3)]  # R^T d
    return [fx * pc[0] / pc[2] + cx, fy * pc[1] / pc[2] + cy, pc[2]]


def main():
    rows = []
    for p in POINTS:
        for name, camera in CAMERAS.items():
            col, row, depth = project(camera, p)
            rows.append({"camera": name, "world": list(p), "col": col, "row": row, "depth": depth})
    print(json.dumps({"source": "scripts/golden_projection.py", "projections": rows}, indent=1))


if __name__ == "__main__":
    main()
