"""Add pip's ``--hash`` lines to a pinned requirements file for this lock's target (see .lock-header).

``pip-compile --generate-hashes`` hashes every file of every platform, which takes over an hour here (the
CUDA wheels of torch alone are several GB). The lock targets one platform, so it needs only the hashes of the
files pip would install on it: pip's own resolver reports them (``pip install --dry-run --report``) without
downloading what the index already hashes. Usage::

    python tools/hash_lock.py environment.lock          # rewrites the file in place

The pins and their ``# via`` comments are kept as they are; every pin gains the sha256 of its target file.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)")


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def target_hashes(pins: list[str]) -> dict[str, str]:
    """name -> sha256 of the file pip picks for each ``name==version`` on this platform and Python."""
    with tempfile.TemporaryDirectory() as tmp:
        req, report = Path(tmp) / "pins.txt", Path(tmp) / "report.json"
        req.write_text("\n".join(pins) + "\n")
        subprocess.run(
            [
                sys.executable,
                "-m",
                "pip",
                "install",
                "--quiet",
                "--dry-run",
                "--ignore-installed",
                "--no-deps",
                "--report",
                str(report),
                "-r",
                str(req),
            ],
            check=True,
        )
        items = json.loads(report.read_text())["install"]
    out = {}
    for item in items:
        hashes = item["download_info"].get("archive_info", {}).get("hashes", {})
        if "sha256" not in hashes:
            raise SystemExit(f"no sha256 for {item['metadata']['name']} ({item['download_info']['url']})")
        out[canonical(item["metadata"]["name"])] = hashes["sha256"]
    return out


def main(path: str) -> None:
    lines = Path(path).read_text().splitlines()
    lines = [ln for ln in lines if not ln.strip().startswith("--hash=")]
    lines = [ln.rstrip(" \\") if PIN.match(ln) else ln for ln in lines]
    pins = [m.group(0) for ln in lines if (m := PIN.match(ln))]
    hashes = target_hashes(pins)
    out = []
    for ln in lines:
        m = PIN.match(ln)
        if m is None:
            out.append(ln)
            continue
        out += [f"{m.group(0)} \\", f"    --hash=sha256:{hashes[canonical(m.group(1))]}"]
    Path(path).write_text("\n".join(out) + "\n")
    print(f"{path}: {len(pins)} pins hashed")


if __name__ == "__main__":
    main(sys.argv[1])
