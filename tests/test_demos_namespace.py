"""Minari namespaces (issue 26): a dataset recorded into ROOT/firenav/NAME-v0 stores the id firenav/NAME-v0, so
Minari lists it where it lies; a bare NAME-vN means $MINARI_DATASETS_PATH/firenav/NAME-vN."""

from __future__ import annotations

import warnings

import pytest

pytest.importorskip("minari")

from firenav.dataset import dataset_root, minari_id  # noqa: E402
from firenav.demos.dataset import merge, summary  # noqa: E402
from firenav.demos.record import record_agent  # noqa: E402


def _listed(root, monkeypatch) -> dict:
    import minari

    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "Misconfigured dataset ..." is a warning: make it fail the test
        return minari.list_local_datasets()


def test_minari_id_follows_the_folder(tmp_path):
    assert minari_id(tmp_path / "firenav" / "a-v0") == (tmp_path, "firenav/a-v0")
    assert minari_id(tmp_path / "plain" / "a-v0") == (tmp_path / "plain", "a-v0")
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "namespace_metadata.json").write_text("{}")
    assert minari_id(tmp_path / "mine" / "a-v0") == (tmp_path, "mine/a-v0")


def test_record_into_a_namespace_folder_stores_the_namespaced_id(tmp_path, monkeypatch):
    root = tmp_path / "minari"
    record_agent("oracle", str(root / "firenav" / "ns-v0"), scenario="tiny", coverages=(0.1,), episodes=1)
    assert summary(root / "firenav" / "ns-v0")["dataset_id"] == "firenav/ns-v0"
    merge([root / "firenav" / "ns-v0"], root / "firenav" / "merged-v0")  # written through a staging folder
    assert summary(root / "firenav" / "merged-v0")["dataset_id"] == "firenav/merged-v0"
    listed = _listed(root, monkeypatch)
    assert {"firenav/ns-v0", "firenav/merged-v0"} <= set(listed)
    import minari

    assert minari.load_dataset("firenav/ns-v0").total_episodes == 1


def test_a_bare_id_means_firenavs_namespace_in_minaris_root(tmp_path, monkeypatch):
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    monkeypatch.chdir(tmp_path / "..")
    assert dataset_root("bare-v3") == tmp_path / "firenav" / "bare-v3"
    record_agent("oracle", "bare-v3", scenario="tiny", coverages=(0.1,), episodes=1)
    assert (tmp_path / "firenav" / "bare-v3" / "data" / "metadata.json").exists()
    assert "firenav/bare-v3" in _listed(tmp_path, monkeypatch)
    # an existing plain dataset of that id in Minari's root keeps its place
    (tmp_path / "old-v0" / "data").mkdir(parents=True)
    assert dataset_root("old-v0") == tmp_path / "old-v0"
