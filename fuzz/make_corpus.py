#!/usr/bin/env python3
"""Writes the seed corpus of the fuzz targets (fuzz/corpus/<target>/) from a synthetic sequence and
the stripe capture in docs/img. Run once by hand (numpy + pillow):

    cargo xtask synth --text hi --out target/fuzz-seq --seed 3
    python3 fuzz/make_corpus.py target/fuzz-seq
"""
import io
import json
import sys
from pathlib import Path

import numpy as np
from PIL import Image

seq = Path(sys.argv[1] if len(sys.argv) > 1 else "target/fuzz-seq")
root = Path(__file__).resolve().parent / "corpus"


def put(target: str, name: str, data: bytes) -> None:
    folder = root / target
    folder.mkdir(parents=True, exist_ok=True)
    (folder / name).write_bytes(data)


def png16(depth: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(depth.astype(np.uint16)).save(out, format="PNG")
    return out.getvalue()


frames = sorted((seq / "depth").glob("*.png"))
for k, path in enumerate(frames[:: max(1, len(frames) // 3)][:3]):
    depth = np.array(Image.open(path)).astype(np.uint16)
    small = depth[::10, ::10][:48, :64]  # 64×48, the depth_png target's camera
    put("depth_png", f"frame{k}.png", png16(small))
    h, w = small.shape
    put("features", f"frame{k}", bytes([w - 8, h - 8, 0]) + small.astype("<u2").tobytes())
put("depth_png", "zeros.png", png16(np.zeros((48, 64))))
put("camera_json", "camera.json", (seq / "camera.json").read_bytes())
put("camera_json", "open3d.json", json.dumps({"width": 640, "height": 480,
    "intrinsic_matrix": [525.0, 0, 0, 0, 525.0, 0, 319.5, 239.5, 1]}).encode())
put("keyboard_json", "keyboard.json", (seq / "keyboard.json").read_bytes())
rig = {"camera": {"width": 640, "height": 480, "fx": 575, "fy": 575, "cx": 319.5, "cy": 239.5,
                  "distortion": [0.05, -0.1, 0.001, -0.001, 0.0]},
       "projector": {"width": 1024, "height": 768, "fx": 1400, "fy": 1400, "cx": 511.5, "cy": 383.5},
       "projector_from_camera": {"rotation_vector": [0, 0.2, 0], "translation_mm": [-120, 0, 10]},
       "pattern": {"orientation": "vertical", "stripe_width_px": 8, "offset_px": 0,
                   "de_bruijn": {"colors": 6, "window": 4}}}
put("rig_json", "generated.json", json.dumps(rig).encode())
rig["pattern"] = {"orientation": "vertical", "stripe_width_px": 8, "offset_px": 0,
                  "colors": ["#ff0000", "#00ff00", "#0000ff", "#ffff00", "#ff00ff", "#00ffff"] * 3}
put("rig_json", "explicit.json", json.dumps(rig).encode())
out = seq.parent / (seq.name + ".out")
lines = []
for name in ["groundtruth.jsonl", "events.jsonl"]:
    lines += (seq / name).read_text().splitlines()[:3]
if (out / "tracks.jsonl").exists():
    lines += (out / "tracks.jsonl").read_text().splitlines()[:3]
for k, line in enumerate(lines):
    put("jsonl", f"line{k}.jsonl", line.encode() + b"\n")
capture = np.array(Image.open(Path(__file__).resolve().parent.parent / "docs/img/stripes_capture.png").convert("RGB"))
for k, (y, x) in enumerate([(200, 250), (300, 300), (100, 400)]):
    crop = capture[y:y + 40, x:x + 48]
    h, w, _ = crop.shape
    put("stripe_decode", f"crop{k}", bytes([w - 16, h - 8]) + crop.tobytes())
print(f"wrote {sum(1 for _ in root.rglob('*') if _.is_file())} seeds under {root}")
