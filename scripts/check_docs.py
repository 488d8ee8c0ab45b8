#!/usr/bin/env python3
"""Checks every fenced code block of README.md and docs/*.md.

    python3 scripts/check_docs.py [--ssr target/release/ssr] [--python PYTHON]

The rules (docs/README.md states them for readers):

- `rust` blocks are doctests of the facade crate: this script checks that
  src/lib.rs includes every page that has one (`cargo test` runs them);
- `python` blocks run, in order, with PYTHON (the interpreter where the
  `ssr` package is installed), from the repository root;
- the commands write under target/readme and target/guide, which this
  script empties first;
- `sh` blocks run, in order, with bash from the repository root, with the
  `ssr` program's folder and PYTHON's folder first on PATH;
  `cargo run --release -p ssr-cli -- ARGS` runs as `ssr ARGS` (the program
  the test command built), and a line that .ci/run itself runs, word for
  word, is not run twice;
- `sh parse-only` blocks hold commands that take minutes to hours: each
  `ssr` command is parsed with SSR_PARSE_ONLY=1 (every argument checked,
  nothing run), each example or bench it names must exist, and each script
  must pass `bash -n`;
- `text` blocks are program output and file layouts, not code.

Any other fence, or a command this script cannot check, is an error.
"""

import argparse
import os
import pathlib
import re
import shlex
import shutil
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parent.parent
FENCE = re.compile(r"^(\s*)```(.*)$")


def blocks(path):
    """(line number, info string, code) of each fenced block of a page."""
    lines = path.read_text().splitlines()
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, info = m.group(1), m.group(2).strip()
        start = i + 1
        body = []
        i += 1
        while i < len(lines) and lines[i].strip() != "```":
            line = lines[i]
            body.append(line[len(indent):] if line.startswith(indent) else line)
            i += 1
        if i == len(lines):
            raise SystemExit(f"{path}:{start}: the block opened here is never closed")
        yield start, info, "\n".join(body) + "\n"
        i += 1


def commands(code):
    """The commands of a shell block: continuation lines joined, comments and blanks left out."""
    joined, current = [], ""
    for line in code.splitlines():
        stripped = line.strip()
        if not current and (not stripped or stripped.startswith("#")):
            continue
        if stripped.endswith("\\"):
            current += stripped[:-1] + " "
            continue
        joined.append((current + stripped).strip())
        current = ""
    if current:
        joined.append(current.strip())
    return joined


CARGO_RUN_SSR = re.compile(r"^cargo run --release -p ssr-cli(?: --features \S+)? -- ")


def as_built(command):
    """`cargo run --release -p ssr-cli -- ARGS` as `ssr ARGS`: the program
    `cargo test --workspace --release` already built, rather than a second
    build of the same program with the features of ssr-cli alone."""
    return CARGO_RUN_SSR.sub("ssr ", command)


def ci_lines():
    return {line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()}


def check_parse_only(where, command, ssr, env):
    words = shlex.split(command)
    while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
        words = words[1:]  # environment assignments
    if words[:2] == ["cargo", "run"] and "--example" in words:
        name = words[words.index("--example") + 1]
        if not (REPO / "examples" / f"{name}.rs").is_file():
            raise SystemExit(f"{where}: example `{name}` does not exist")
        return
    if words[:2] == ["cargo", "run"] and "--" in words:
        args = words[words.index("--") + 1:]
        run = subprocess.run([str(ssr), *args], env={**env, "SSR_PARSE_ONLY": "1"}, capture_output=True, text=True)
        if run.returncode != 0:
            raise SystemExit(f"{where}: `ssr {' '.join(args)}` does not parse:\n{run.stderr}")
        return
    if words[:2] == ["cargo", "bench"]:
        names = [words[i + 1] for i, w in enumerate(words) if w == "--bench"]
        manifest = (REPO / "Cargo.toml").read_text()
        for name in names:
            if f'name = "{name}"' not in manifest or not (REPO / "benches" / f"{name}.rs").is_file():
                raise SystemExit(f"{where}: bench `{name}` does not exist")
        return
    if words[:2] in (["cargo", "test"], ["cargo", "build"]):
        # `-p CRATE` looks in that crate; its `--features` must exist there.
        crate_dir = REPO
        if "-p" in words:
            crate = words[words.index("-p") + 1]
            crate_dir = REPO / "crates" / crate
            if not (crate_dir / "Cargo.toml").is_file():
                raise SystemExit(f"{where}: crate `{crate}` does not exist")
        if "--features" in words:
            manifest = (crate_dir / "Cargo.toml").read_text()
            for feature in words[words.index("--features") + 1].split(","):
                if not re.search(rf"^{re.escape(feature)} = ", manifest, re.M):
                    raise SystemExit(f"{where}: feature `{feature}` is not a feature of {crate_dir.name}")
        for i, w in enumerate(words):
            if w == "--test":
                name = words[i + 1]
                if not (crate_dir / "tests" / f"{name}.rs").is_file():
                    raise SystemExit(f"{where}: test `{name}` does not exist")
        return
    if words[0].startswith("scripts/"):
        script = REPO / words[0]
        if not script.is_file():
            raise SystemExit(f"{where}: script `{words[0]}` does not exist")
        if subprocess.run(["bash", "-n", str(script)]).returncode != 0:
            raise SystemExit(f"{where}: `{words[0]}` is not valid bash")
        return
    raise SystemExit(f"{where}: no way to check `{command}` without running it")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ssr", default=str(REPO / "target" / "release" / "ssr"))
    parser.add_argument("--python", default=sys.executable)
    args = parser.parse_args()
    ssr = pathlib.Path(args.ssr).resolve()
    python = pathlib.Path(args.python).absolute()
    if not ssr.is_file():
        raise SystemExit(f"the ssr program is not at {ssr}: build it with `cargo build --release -p ssr-cli`")
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(ssr.parent), str(python.parent), env.get("PATH", "")])

    # The pages' commands write under these folders; each check starts clean.
    for scratch in ("target/readme", "target/guide"):
        shutil.rmtree(REPO / scratch, ignore_errors=True)

    pages = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
    lib_rs = (REPO / "src" / "lib.rs").read_text()
    in_ci = ci_lines()
    counts = {"rust": 0, "python": 0, "sh": 0, "parse-only": 0, "text": 0, "by .ci/run": 0}
    for page in pages:
        rel = page.relative_to(REPO)
        for line, info, code in blocks(page):
            where = f"{rel}:{line}"
            words = info.split()
            lang = words[0] if words else ""
            if lang == "rust":
                include = f'include_str!("../{rel.as_posix()}")'
                if include not in lib_rs:
                    raise SystemExit(f"{where}: a Rust block, and src/lib.rs does not include {rel} as doctests")
                counts["rust"] += 1
            elif lang == "text":
                counts["text"] += 1
            elif lang == "python":
                start = time.time()
                run = subprocess.run([str(python), "-c", code], cwd=REPO, env=env, capture_output=True, text=True)
                if run.returncode != 0:
                    raise SystemExit(f"{where}: the Python block failed:\n{run.stdout}\n{run.stderr}")
                print(f"{where}: python ran ({time.time() - start:.1f} s)")
                counts["python"] += 1
            elif lang == "sh" and words[1:] == ["parse-only"]:
                for command in commands(code):
                    check_parse_only(where, command, ssr, env)
                    counts["parse-only"] += 1
                print(f"{where}: parsed")
            elif lang == "sh" and len(words) == 1:
                for command in commands(code):
                    if command in in_ci:
                        counts["by .ci/run"] += 1
                        continue
                    start = time.time()
                    run = subprocess.run(["bash", "-euo", "pipefail", "-c", as_built(command)], cwd=REPO, env=env, capture_output=True, text=True)
                    if run.returncode != 0:
                        raise SystemExit(f"{where}: `{command}` failed:\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
                    print(f"{where}: ran `{command[:70]}` ({time.time() - start:.1f} s)")
                    counts["sh"] += 1
            else:
                raise SystemExit(f"{where}: a block marked `{info}`: use rust, python, sh, sh parse-only or text")
    print("checked: " + ", ".join(f"{n} {k}" for k, n in counts.items()))


if __name__ == "__main__":
    main()
