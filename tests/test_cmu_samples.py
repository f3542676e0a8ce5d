"""The CMU clips shipped with the kit are unmodified copies, named as in the clip folder."""

import csv
import hashlib

import pytest

from actionkit.motion import cmu


@pytest.mark.parametrize("name", sorted(cmu.SAMPLES))
def test_sample_is_an_unmodified_copy(name):
    path = cmu.sample_bvh(name)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    assert digest in (cmu.DATA_DIR / "LICENSE_PROVENANCE.md").read_text()
    manifest = cmu.cmu_dir() / "MANIFEST.csv"
    if not manifest.exists():
        pytest.skip("the shared CMU folder is not here")
    with open(manifest, newline="") as fh:
        rows = {r["file"]: r for r in csv.DictReader(fh)}
    assert rows[name]["sha256"] == digest


def test_unknown_sample_is_refused():
    with pytest.raises(ValueError, match="expected one of"):
        cmu.sample_bvh("walk/99_99.bvh")


def test_samples_load_without_the_clip_folder(tmp_path, monkeypatch):
    if not (cmu.cmu_dir() / "MANIFEST.csv").exists():
        pytest.skip("the shared CMU folder is not here")
    with_folder = cmu.load_cmu_joints("jump/16_02_cmunames.bvh")
    monkeypatch.setenv("ACTIONKIT_CMU_DIR", str(tmp_path))  # an empty folder: repository only
    alone = cmu.load_cmu_joints("jump/16_02_cmunames.bvh")
    assert alone.shape == with_folder.shape and (alone == with_folder).all()


def test_manifest_row_falls_back_to_the_packaged_samples(tmp_path):
    # an empty folder stands for a machine without the shared CMU clips
    row = cmu.manifest_row("jump/02_04.bvh", root=tmp_path)
    assert row["cmu_description"] == "jump, balance" and row["fps"] == "120"
    with pytest.raises(FileNotFoundError, match="climb/01_02.bvh: not a packaged sample"):
        cmu.manifest_row("climb/01_02.bvh", root=tmp_path)
    (tmp_path / "MANIFEST.csv").write_text("file,action\nclimb/01_02.bvh,climb\n")
    assert cmu.manifest_row("climb/01_02.bvh", root=tmp_path)["action"] == "climb"
    with pytest.raises(KeyError, match="not in"):
        cmu.manifest_row("climb/99_99.bvh", root=tmp_path)
