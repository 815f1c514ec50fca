"""`sumo-svo keep`: a finished run folder into checkpoints/ (and its evaluations into a results folder),
never losing data: an unfinished, locked or conflicting run is refused with the reason; keeping twice is a
no-op."""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

from sumo_svo.cli import main

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "checkpoints" / "bottleneck-truesvo-s0"
EVALUATED = ROOT / "docs" / "results" / "stage1" / "bottleneck-truesvo-s0"


def a_finished_run(tmp_path: Path) -> Path:
    """A run folder as training and the sweep leave it: the committed run's files, its evaluations, and the
    big things that are not kept (replay memory, intermediate checkpoints)."""
    run = tmp_path / "runs" / "bottleneck-truesvo-s0"
    shutil.copytree(COMMITTED, run)
    shutil.copy(EVALUATED / "eval-200.csv", run / "eval-200.csv")
    (run / "voi").mkdir()
    for name in ("eval-true.csv", "voi.md"):
        shutil.copy(EVALUATED / "voi" / name, run / "voi" / name)
    (run / "buffer").mkdir()
    (run / "buffer" / "memory.npz").write_bytes(b"replay")
    (run / "ckpt-000050000.pt").write_bytes(b"intermediate")
    return run


def test_a_finished_run_is_kept_once_and_a_second_keep_changes_nothing(tmp_path, capsys):
    run = a_finished_run(tmp_path)
    ckpts, results = tmp_path / "checkpoints", tmp_path / "results"
    args = ["keep", str(run), "--checkpoints", str(ckpts), "--results", str(results)]
    assert main(args) == 0
    assert "10 file(s) written, 0 already the same" in capsys.readouterr().out
    assert sorted(p.name for p in (ckpts / run.name).iterdir()) == sorted(p.name for p in COMMITTED.iterdir())
    for p in COMMITTED.iterdir():
        assert (ckpts / run.name / p.name).read_bytes() == p.read_bytes(), p.name
    assert (results / run.name / "eval-200.csv").read_bytes() == (EVALUATED / "eval-200.csv").read_bytes()
    assert sorted(p.name for p in (results / run.name / "voi").iterdir()) == ["eval-true.csv", "voi.md"]
    assert not (ckpts / run.name / "buffer").exists() and not list((ckpts / run.name).glob("ckpt-*"))
    assert main(args) == 0
    assert "0 file(s) written, 10 already the same" in capsys.readouterr().out


def test_keep_refuses_what_would_lose_data_and_says_how_to_go_on(tmp_path, capsys):
    run = a_finished_run(tmp_path)
    ckpts = tmp_path / "checkpoints"
    assert main(["keep", str(run), "--checkpoints", str(ckpts)]) == 0
    capsys.readouterr()
    kept_log = (ckpts / run.name / "train.csv").read_bytes()

    with open(run / "train.csv", "a") as fh:  # the run went on (or another run has this name)
        fh.write("more\n")
    (ckpts / run.name / "stale.txt").write_text("of the kept run only")
    assert main(["keep", str(run), "--checkpoints", str(ckpts)]) == 2
    err = capsys.readouterr().err
    assert "would replace files that differ from the run's" in err and "train.csv" in err and "--force" in err
    assert (ckpts / run.name / "train.csv").read_bytes() == kept_log  # untouched, nothing half-written
    assert main(["keep", str(run), "--checkpoints", str(ckpts), "--force"]) == 0
    assert (ckpts / run.name / "train.csv").read_bytes() == (run / "train.csv").read_bytes()
    assert not (ckpts / run.name / "stale.txt").exists()  # replaced whole: no file of the old kept run is left
    assert not list(ckpts.glob(".*keep-*"))  # no staging folder left behind
    capsys.readouterr()

    (run / "final.pt").unlink()  # training has not finished
    assert main(["keep", str(run), "--checkpoints", str(tmp_path / "other")]) == 2
    assert "unfinished (a decision run without final.pt): resume it" in capsys.readouterr().err
    assert not (tmp_path / "other").exists()
    assert main(["keep", str(run), "--checkpoints", str(tmp_path / "other"), "--unfinished"]) == 0
    capsys.readouterr()

    for holder in (os.getppid(), os.getpid()):  # a live process (this one included) writes there
        (run / ".lock").write_text(str(holder))
        assert main(["keep", str(run), "--checkpoints", str(tmp_path / "third")]) == 2
        err = capsys.readouterr().err
        assert f"held by the live process {holder}" in err and "unfinished" not in err  # the lock is checked first
        assert (run / ".lock").read_text() == str(holder) and not (tmp_path / "third").exists()  # left alone
    (run / ".lock").write_text("999999999")  # a dead process's lock does not stand in the way, and stays
    assert main(["keep", str(run), "--checkpoints", str(tmp_path / "third"), "--unfinished"]) == 0
    assert (run / ".lock").read_text() == "999999999"
    (run / ".lock").unlink()
    capsys.readouterr()

    (run / "best.pt").unlink()
    assert main(["keep", str(run), "--checkpoints", str(ckpts)]) == 2
    assert "has no best.pt" in capsys.readouterr().err
    assert main(["keep", str(tmp_path / "nowhere")]) == 2
    assert "no such run folder" in capsys.readouterr().err


def test_keep_takes_no_evaluation_that_is_under_way(tmp_path, capsys):
    """A voi/ folder whose report is older than one of its CSVs (an evaluation still writing, or cut off)
    is not kept; once the report is written after it, it is."""
    run = a_finished_run(tmp_path)
    report = run / "voi" / "voi.md"
    os.utime(report, ns=(report.stat().st_atime_ns, (run / "voi" / "eval-true.csv").stat().st_mtime_ns - 10**10))
    args = ["keep", str(run), "--checkpoints", str(tmp_path / "c"), "--results", str(tmp_path / "r")]
    assert main(args) == 2
    assert "voi.md is missing or older than its CSVs" in capsys.readouterr().err and not (tmp_path / "r").exists()
    report.touch()
    assert main(args) == 0 and (tmp_path / "r" / run.name / "voi" / "eval-true.csv").exists()


def test_a_recognition_run_is_finished_at_its_budget_or_its_early_stop():
    from sumo_svo.experiments.keep import unfinished

    assert unfinished(ROOT / "checkpoints" / "recog-merge-s0-full") is None  # 150,000 of 150,000 updates
    assert unfinished(COMMITTED) is None


def test_a_recognition_run_cut_off_before_its_budget_is_unfinished(tmp_path):
    from sumo_svo.experiments.keep import unfinished

    run = tmp_path / "recog"
    shutil.copytree(ROOT / "checkpoints" / "recog-merge-s0-full", run)
    lines = (run / "train.csv").read_text().splitlines(keepends=True)
    body = [ln for ln in lines if not ln.startswith("#")]
    (run / "train.csv").write_text("".join([ln for ln in lines if ln.startswith("#")] + body[:11]))  # 10 validations
    assert unfinished(run) == "a recognition run at 20000 of its 150000 updates, not stopped early"


def test_the_early_stop_is_read_with_the_trainers_rule_ties_included(tmp_path):
    """Only a strictly lower validation error is a new best (recognition/train.py): with patience 2, errors
    0.5, 0.5, 0.6 have stopped early; 0.5, 0.4, 0.45 have not."""
    from sumo_svo.experiments.keep import unfinished

    run = tmp_path / "recog"
    shutil.copytree(ROOT / "checkpoints" / "recog-merge-s0-full", run)
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "patience": 2}))
    header = (run / "train.csv").read_text().splitlines()[1]
    columns = header.split(",")

    def log(errors):
        rows = [",".join(str(k * 2000 + 2000) if c == "updates" else str(e) if c == "val_mae" else "0" for c in columns)
                for k, e in enumerate(errors)]
        (run / "train.csv").write_text("\n".join([header, *rows]) + "\n")

    log([0.5, 0.5, 0.6])
    assert unfinished(run) is None
    log([0.5, 0.4, 0.45])
    assert unfinished(run) == "a recognition run at 6000 of its 150000 updates, not stopped early"


def test_a_decision_run_resumed_with_a_larger_budget_is_unfinished_until_it_reaches_it(tmp_path):
    from sumo_svo.experiments.keep import unfinished

    run = a_finished_run(tmp_path)
    config = json.loads((run / "config.json").read_text())
    (run / "config.json").write_text(json.dumps({**config, "total_steps": 150_000}))
    assert unfinished(run) == "a decision run whose final.pt is at 100000 of its 150000 decisions"


def test_keep_replaces_no_file_and_no_unrelated_folder_and_undoes_a_cut_off_keep(tmp_path, capsys):
    run = a_finished_run(tmp_path)
    ckpts, results = tmp_path / "checkpoints", tmp_path / "results"
    ckpts.mkdir()
    (ckpts / run.name).write_text("a file where the kept folder would go")
    assert main(["keep", str(run), "--checkpoints", str(ckpts)]) == 2
    assert "would replace files" in capsys.readouterr().err
    (ckpts / run.name).unlink()
    (results / run.name).mkdir(parents=True)
    (results / run.name / "notes.md").write_text("another run's results")
    assert main(["keep", str(run), "--checkpoints", str(ckpts), "--results", str(results)]) == 2
    assert "would replace files" in capsys.readouterr().err and not (ckpts / run.name).exists()
    # A keep cut off between moving the old folder aside and renaming the new one in: the next keep puts the
    # old folder back first (here it holds the same run, so nothing needs writing) and leaves no leftover.
    (results / run.name).rename(tmp_path / "unrelated")
    assert main(["keep", str(run), "--checkpoints", str(ckpts)]) == 0
    (ckpts / run.name).rename(ckpts / f".{run.name}.keep-old")
    (ckpts / f".{run.name}.keep-tmp").mkdir()
    capsys.readouterr()
    assert main(["keep", str(run), "--checkpoints", str(ckpts)]) == 0
    assert "0 file(s) written, 7 already the same" in capsys.readouterr().out
    assert sorted(p.name for p in ckpts.iterdir()) == [run.name]


def test_the_evaluations_of_a_committed_run_are_kept_alone_and_only_if_they_are_of_it(tmp_path, capsys):
    # The sweep evaluates a committed run into runs/<name>/voi without training it: that folder has no
    # checkpoint, and what is kept from it is the evaluations, checked against the committed best.pt.
    run = tmp_path / "runs" / "bottleneck-truesvo-s0"
    (run / "voi").mkdir(parents=True)
    shutil.copy(EVALUATED / "eval-200.csv", run / "eval-200.csv")
    for name in ("eval-true.csv", "voi.md"):
        shutil.copy(EVALUATED / "voi" / name, run / "voi" / name)
    results = tmp_path / "results"
    before = sorted(p.name for p in COMMITTED.iterdir())
    assert main(["keep", str(run), "--checkpoints", str(ROOT / "checkpoints"), "--results", str(results)]) == 0
    assert "3 file(s) written" in capsys.readouterr().out
    assert (results / run.name / "voi" / "eval-true.csv").read_bytes() == (EVALUATED / "voi" / "eval-true.csv").read_bytes()
    assert sorted(p.name for p in COMMITTED.iterdir()) == before  # the committed run is untouched
    # without --results there is nothing to keep, and an evaluation of another checkpoint is refused
    assert main(["keep", str(run), "--checkpoints", str(ROOT / "checkpoints")]) == 2
    assert "has no config.json" in capsys.readouterr().err
    csv = run / "voi" / "eval-true.csv"
    lines = csv.read_text().splitlines(keepends=True)
    meta = json.loads(lines[0][1:])
    csv.write_text("# " + json.dumps({**meta, "checkpoint_sha256": "0" * 64}) + "\n" + "".join(lines[1:]))
    (run / "voi" / "voi.md").touch()  # the report stays the newest file
    assert main(["keep", str(run), "--checkpoints", str(ROOT / "checkpoints"), "--results", str(tmp_path / "r2")]) == 2
    assert "is not an evaluation of the committed" in capsys.readouterr().err
    assert not (tmp_path / "r2").exists()
