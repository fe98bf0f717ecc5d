"""Shared helpers of the Python tests: the `pdd` binary (PDD_BIN, default target/debug/pdd)
and a small converted synthetic dataset."""
import os
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parents[2]
PDD = os.environ.get("PDD_BIN", str(ROOT / "target" / "debug" / "pdd"))


def make_dataset(tmp, drivers=2):
    raw, out = tmp / "raw", tmp / "ds"
    subprocess.run([PDD, "synth", "--drivers", str(drivers), "--duration-scale", "0.2", "--image-size", "32x16", "--out", str(raw)], check=True, capture_output=True)
    subprocess.run([PDD, "convert", str(raw), "--out", str(out)], check=True, capture_output=True)
    return raw, out
