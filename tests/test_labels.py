"""Labels are not paths: a study, variant, tune.name or tag key that could name a file outside the
store or --out is refused with one line before anything is written; --study is text, never parsed
as sweep grammar; reports name files after labels and conditions only through a safe stem."""

import pytest

from lbexp.store import Store
from tests.helpers import TINY, invoke

BAD = ["a/b", "..", "x..y", "a\\b", "tab\there", "esc\x1b[31mred", "n" * 201, ""]


def _refused(r, key):
    assert r.exit_code == 2 and r.output.startswith(f"error: {key}: ") and r.output.count("\n") == 1, r.output
    assert "\x1b" not in r.output and "\t" not in r.output, repr(r.output)      # echoed escaped, never raw


def _files(root):
    return sorted(p for p in root.rglob("*"))


@pytest.mark.parametrize("label", BAD)
def test_a_bad_study_is_refused_before_anything_is_written(tmp_path, label):
    store = tmp_path / "runs"
    _refused(invoke("run", *TINY, "--study", label, "--store", store), "--study")
    if label and "\x1b" not in label and "\t" not in label and "\\" not in label:     # Hydra's grammar: quote it
        _refused(invoke("run", *TINY, f"study='{label}'", "--store", store), "study")
    assert not store.exists()


@pytest.mark.parametrize("args, key", [
    (["--tag", "a/b=1"], "--tag"), (["--tag", "k=v\x1b[2J"], "--tag"), (["--tag", "k=line\nbreak"], "--tag"),
    (["--note", "two\nlines"], "--note"), (["--tag", "k" * 201 + "=1"], "--tag")])
def test_a_bad_tag_is_refused_and_never_echoed_raw(tmp_path, args, key):
    store = tmp_path / "runs"
    r = invoke("run", *TINY, *args, "--store", store)
    _refused(r, key)
    assert "\n" not in r.output[:-1]
    assert not store.exists()


def test_study_by_flag_is_text_not_sweep_grammar(tmp_path):
    # issue 24: --study 'a b,c' made two studies, '${oc.env:HOME}' stored the home directory,
    # a non-ASCII name was a lexer error naming no key
    store = tmp_path / "runs"
    for label in ("a b,c", "${oc.env:HOME}", "étude", "x=1"):
        r = invoke("run", *TINY, "--study", label, "--store", store)
        assert r.exit_code == 0, r.output
    assert sorted(set(Store(store).runs()["study"])) == sorted(["a b,c", "${oc.env:HOME}", "étude", "x=1"])
    assert "--study 'a b,c'" in Store(store).summary()["command"].iloc[0]


@pytest.mark.parametrize("args", [["tune.name=a/b", "gains.ke=interval(1, 20)"],
                                  ["experiment=fair_table1", "study=a/b"],
                                  ["experiment=fair_table1", "tune.controllers.dnn=a/b"]])
def test_tune_refuses_a_bad_label_before_any_run(tmp_path, args):
    pytest.importorskip("optuna")
    store = tmp_path / "runs"
    r = invoke("tune", *TINY, *args, "--store", store)
    assert r.exit_code == 2 and r.output.count("\n") == 1 and "must not contain '/'" in r.output, r.output
    assert not store.exists()


def test_report_names_files_inside_out_whatever_the_condition(tmp_path):
    store = tmp_path / "runs"
    r = invoke("run", "-m", *TINY, "seed=0,1", "dropout.keep=3,5", "--study", "s", "--tag", "src=x", "--store", store,
               "-q")
    assert r.exit_code == 0, r.output
    out = tmp_path / "deep" / "out"
    before = set(_files(tmp_path))
    r = invoke("report", "grid", "--study", "s", "--x", "dropout.keep", "--metric", "e_rms",
               "--where", "tag.src!=../../../escape/x",
               "--store", store, "--out", out)
    assert r.exit_code == 0, r.output
    new = set(_files(tmp_path)) - before
    assert new and all(out in p.parents or p == out or p in out.parents for p in new), sorted(new)
    assert all(p.parent == out for p in new if p.is_file())
    for bad in ("a/b", "../x"):
        r = invoke("report", "fair", "--study", bad, "--store", store, "--out", out)
        _refused(r, "--study")


def test_stems_are_safe_file_names():
    from lbexp.report import file_stem
    for parts in (["s", "x=../../etc"], ["a/b", "c\\d"], ["..", "..."], ["é", "\x00"], ["k" * 500]):
        stem = file_stem(*parts)
        assert "/" not in stem and "\\" not in stem and ".." not in stem and not stem.startswith(".")
        assert stem.isascii() and stem.isprintable() and 0 < len(stem) <= 120
    assert file_stem("k" * 500) != file_stem("k" * 499)
