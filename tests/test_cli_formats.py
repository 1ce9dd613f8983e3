"""``mspp render`` and ``mspp info`` on every format; reader options, window presets,
ParaView colour maps and announced downsampling through the command line."""

from __future__ import annotations

import json
import shutil

import nibabel as nib
import numpy as np
import pytest
import tifffile
from PIL import Image
from .volume_writers import write_legacy_vtk, write_slc, write_vti

import mspp
from mspp import tfio
from mspp.cli import main
from mspp.windows import WINDOW_PRESETS, resolve_window


@pytest.fixture(scope="session")
def format_files(tmp_path_factory, datasets, dicom_series):
    """nut (uint8) in every format, and the headsq DICOM series: {label: (path, extra args)}."""
    d = tmp_path_factory.mktemp("formats")
    a = np.asarray(mspp.load(datasets / "nut.nrrd").data)
    nz, ny, nx = a.shape
    files = {"nrrd": (datasets / "nut.nrrd", [])}
    shutil.copy(datasets / "nut.nrrd", d / "nut.nrrd")
    nib.save(nib.Nifti1Image(a.transpose(2, 1, 0), np.diag([-1.0, -1, 1, 1])), d / "nut.nii.gz")
    files["nifti"] = (d / "nut.nii.gz", [])
    files["dicom"] = (dicom_series, [])
    tifffile.imwrite(d / "nut.tif", a, photometric="minisblack")
    files["tiff"] = (d / "nut.tif", [])
    (d / "slices").mkdir()
    for z in range(nz):
        tifffile.imwrite(d / "slices" / f"nut_{z:03d}.tif", a[z])
    files["tiff folder"] = (d / "slices", [])
    (d / "nut.raw").write_bytes(a.tobytes())
    files["raw"] = (d / "nut.raw", ["--dims", f"{nx},{ny},{nz}", "--dtype", "uint8"])
    (d / "side.raw").write_bytes(a.astype(">u2").tobytes())
    (d / "side.raw.json").write_text(
        json.dumps({"dims": [nx, ny, nz], "dtype": "uint16", "endian": "big"})
    )
    files["raw sidecar"] = (d / "side.raw", [])
    np.save(d / "nut.npy", a)
    files["numpy"] = (d / "nut.npy", [])
    write_vti(d / "nut.vti", a, "appended-zlib")
    files["vti"] = (d / "nut.vti", [])
    write_legacy_vtk(d / "nut.vtk", a, binary=True)
    files["vtk"] = (d / "nut.vtk", [])
    write_slc(d / "nut.slc", a, compressed=True)
    files["slc"] = (d / "nut.slc", [])
    return files


LABELS = [
    "nrrd",
    "nifti",
    "dicom",
    "tiff",
    "tiff folder",
    "raw",
    "raw sidecar",
    "numpy",
    "vti",
    "vtk",
    "slc",
]


@pytest.mark.parametrize("label", LABELS)
def test_render_and_info_every_format(gl, tmp_path, capsys, format_files, label):
    path, extra = format_files[label]
    out = tmp_path / "o.png"
    code = main(
        [
            "render",
            str(path),
            "-o",
            str(out),
            "--size",
            "32x32",
            "--slices",
            "24",
            "--tf",
            "grayscale",
            "--light-size",
            "32",
            *extra,
        ]
    )
    assert code == 0, capsys.readouterr().err
    img = np.asarray(Image.open(out))
    assert img.shape == (32, 32, 4) and img[..., :3].std() > 0  # a volume, not a flat image
    capsys.readouterr()
    assert main(["info", str(path), *extra]) == 0
    text = capsys.readouterr().out
    fmt = {"tiff folder": "tiff", "raw sidecar": "raw", "numpy": "npy"}.get(label, label)
    assert ["format", fmt] in [line.split() for line in text.splitlines()]
    assert "histogram" in text and "suggested window" in text and "NaN / Inf" in text
    if label != "dicom":
        assert "68 x 41 x 59" in text and "0 .. 255" in text


def test_info_reports_nan_and_writes_histogram_png(tmp_path, capsys, rng):
    a = rng.random((6, 7, 8)).astype(np.float32)
    a[0, 0, :3] = np.nan
    a[1, 1, 1] = np.inf
    np.save(tmp_path / "n.npy", a)
    png = tmp_path / "h.png"
    assert main(["info", str(tmp_path / "n.npy"), "--histogram", str(png), "--bins", "5"]) == 0
    text = capsys.readouterr().out
    assert "3 / 1 (masked when rendered)" in text and "validity channel" in text
    assert text.count(" .. ") >= 6  # value range and 5 histogram rows
    assert Image.open(png).size[0] > 100


def test_max_size_announced_on_one_line(gl, tmp_path, capsys, datasets):
    out = tmp_path / "e.png"
    code = main(
        [
            "render",
            str(datasets / "engine.nrrd"),
            "-o",
            str(out),
            "--max-size",
            "32",
            "--size",
            "24x24",
            "--slices",
            "16",
            "--light-size",
            "24",
        ]
    )
    assert code == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("mspp: warning:")
    assert "downsampled by 8 to 32 x 32 x 16" in err[0] and out.exists()


def test_window_presets(headsq, dicom_series):
    ct = mspp.load(dicom_series)
    assert resolve_window("ct-bone", ct) == (-500.0, 1300.0)
    assert resolve_window("ct-soft", ct) == (-160.0, 240.0)
    assert resolve_window("ct-vessels", ct) == (100.0, 600.0)
    lo, hi = resolve_window("mri", headsq)
    nz = np.asarray(headsq.data)[np.asarray(headsq.data) != 0]
    assert (lo, hi) == pytest.approx(tuple(np.percentile(nz, (1, 99.5))))
    assert resolve_window("full", headsq) == headsq.value_range == (0.0, 3926.0)
    assert set(WINDOW_PRESETS) >= {"ct-bone", "ct-soft", "ct-vessels", "mri"}
    with pytest.warns(mspp.MsppWarning, match="Hounsfield"):
        resolve_window("ct-lung", mspp.Volume(np.arange(8, dtype=np.uint8).reshape(2, 2, 2) + 200))


def test_window_preset_on_the_command_line(gl, tmp_path, capsys, dicom_series):
    out = tmp_path / "ct.png"
    assert (
        main(
            [
                "render",
                str(dicom_series),
                "-o",
                str(out),
                "--window",
                "ct-bone",
                "--size",
                "24x24",
                "--slices",
                "16",
                "--light-size",
                "24",
            ]
        )
        == 0
    )
    with pytest.raises(SystemExit) as exc:
        main(["render", str(dicom_series), "-o", str(out), "--window", "ct-nope"])
    assert exc.value.code == 2 and "ct-bone" in capsys.readouterr().err  # lists the presets


PARAVIEW = [
    {
        "ColorSpace": "Diverging",
        "Name": "Cool to Warm",
        "NanColor": [1, 1, 0],
        "RGBPoints": [
            -1000,
            0.23,
            0.299,
            0.754,
            500,
            0.865,
            0.865,
            0.865,
            2000,
            0.706,
            0.016,
            0.15,
        ],
        "Points": [-1000, 0, 0.5, 0, 200, 0.1, 0.5, 0, 2000, 0.8, 0.5, 0],
    }
]


def test_paraview_colour_map_import(tmp_path):
    path = tmp_path / "pv.json"
    path.write_text(json.dumps(PARAVIEW))
    tf = mspp.load_tf(path)
    assert tf.name == "Cool to Warm" and tf.data_range == (-1000.0, 2000.0)
    assert tf.color[1] == pytest.approx((0.5, 0.865, 0.865, 0.865))  # 500 HU at s = 1/2
    assert np.allclose(tf.opacity, [(0, 0), (0.4, 0.1), (1.0, 0.8)])
    # our schema round-trips, data range included
    mspp.save_tf(tf, tmp_path / "ours.json")
    assert mspp.load_tf(tmp_path / "ours.json") == tf


def test_paraview_midpoint_and_sharpness_are_sampled():
    pv = {"RGBPoints": [0, 0, 0, 0, 10, 1, 1, 1], "Points": [0, 0, 0.25, 0, 10, 1, 0.5, 0]}
    tf = tfio.from_dict(pv)
    s = np.array([p[0] for p in tf.opacity])
    a = np.array([p[1] for p in tf.opacity])
    # midpoint 0.25: half the opacity is reached a quarter of the way along
    assert np.interp(0.25, s, a) == pytest.approx(0.5, abs=0.02)


def test_paraview_range_becomes_the_window(gl, tmp_path, capsys, dicom_series):
    path = tmp_path / "pv.json"
    path.write_text(json.dumps(PARAVIEW))
    from mspp.cli import build_parser
    from mspp.options import scene_from_args

    args = build_parser().parse_args(
        ["render", str(dicom_series), "-o", "x.png", "--tf", str(path)]
    )
    scene = scene_from_args(args, mspp.load(dicom_series))
    assert scene.volume.window == (-1000.0, 2000.0)
    args = build_parser().parse_args(
        ["render", str(dicom_series), "-o", "x.png", "--tf", str(path), "--window", "0,100"]
    )
    assert scene_from_args(args, mspp.load(dicom_series)).volume.window == (0.0, 100.0)


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--dims", "1,2"], "3 comma-separated integers"),
        (["--dims", "0,4,4"], "dims must be positive"),
        (["--dtype", "int128"], "invalid choice"),
        (["--spacing", "1,0,1"], "spacing must be positive"),
        (["--max-size", "0"], "--max-size"),
        (["--format", "nope"], "invalid choice"),
    ],
)
def test_bad_input_options(tmp_path, capsys, argv, message):
    (tmp_path / "v.raw").write_bytes(bytes(64))
    with pytest.raises(SystemExit) as exc:
        main(["info", str(tmp_path / "v.raw"), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
