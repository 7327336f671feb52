"""A sweep folder's files cannot steer the driver: links, stray rows, stale rows of an earlier
sweep and other settings' saves are refused or set aside before anything trains (no Ray)."""

import pytest
import yaml
from conftest import Quiet, lock_held_elsewhere, tiny_sweep

from sb3_robust_cl.config.sweep_file import parse_sweep
from sb3_robust_cl.run.ladders import SKIPPED, Ladders
from sb3_robust_cl.run.results import ResultsStore
from sb3_robust_cl.run.sweep_driver import _next_ready, _resumable_save, run_sweep
from sb3_robust_cl.run.sweep_run import base_row

LADDER = tiny_sweep(
    "ladder",
    {"baseline": {"levels": {"obs": [0.0, 0.1, 0.2, 0.3]}}},
    skip_after_failed_levels=2,
)


@pytest.mark.parametrize("name", [".sweep.lock", ".incoming"])
def test_a_link_in_the_folder_is_refused_and_its_target_untouched(tmp_path, name):
    outside = tmp_path / "outside"
    outside.mkdir()
    target = outside / ("precious.txt" if name == ".sweep.lock" else "inc")
    if name == ".sweep.lock":
        target.write_text("keep me")
    else:
        target.mkdir()
    root = tmp_path / "sweep"
    root.mkdir()
    (root / name).symlink_to(target)
    with pytest.raises(ValueError, match="is a symbolic link"):
        run_sweep(parse_sweep(LADDER), root, console=Quiet())
    if name == ".sweep.lock":
        assert target.read_text() == "keep me"
    else:
        assert list(target.iterdir()) == []
    assert not (root / "rows").exists()


def test_a_local_storage_is_locked_as_its_driver_folder_is(tmp_path):
    storage = tmp_path / "storage"
    storage.mkdir()
    with lock_held_elsewhere(storage / ".sweep.lock"):
        with pytest.raises(ValueError, match=f"another sweep is running on {str(storage)!r}"):
            run_sweep(parse_sweep(LADDER), tmp_path / "b", storage=str(storage), console=Quiet())
    assert not (storage / "rows").exists()


def test_a_bad_row_stops_the_sweep_before_anything_trains(tmp_path):
    """A row of no run of the sweep (a stray file) used to stop it after its first run."""
    store = ResultsStore(tmp_path)
    run = parse_sweep(LADDER).runs[0]
    store.write_row({**base_row(run), "run_id": "zzz", "status": "weird"})
    with pytest.raises(ValueError, match="zzz.json': `status` 'weird'"):
        run_sweep(parse_sweep(LADDER), tmp_path, console=Quiet())
    assert not (tmp_path / "runs").exists()


def test_a_row_under_another_runs_name_is_refused(tmp_path):
    store = ResultsStore(tmp_path)
    first, second = parse_sweep(LADDER).runs[:2]
    store.write_row({**base_row(first), "status": "ok"})
    (tmp_path / "rows" / f"{second.run_id}.json").write_bytes(
        (tmp_path / "rows" / f"{first.run_id}.json").read_bytes()
    )
    with pytest.raises(ValueError, match=f"holds the row of run {first.run_id!r}"):
        store.read_row(second.run_id)
    with pytest.raises(ValueError, match="named after its run"):
        store.rows()


def test_runs_that_would_share_an_id_are_refused():
    twice = tiny_sweep("twice", {"baseline": {"levels": {"obs": [0.1234561, 0.1234562]}}})
    with pytest.raises(ValueError, match=r"two runs of the sweep would be .*obs0\.123456"):
        parse_sweep(twice)


@pytest.mark.parametrize("ladder", [{"step": 1.0e-30, "stop": 1.0}, {"step": 0.1, "stop": 1.0e27}])
def test_a_ladder_too_long_to_divide_is_one_clear_error(ladder):
    sweep = tiny_sweep("long", {"baseline": {"levels": {"obs": ladder}}})
    with pytest.raises(ValueError, match=r"the ladder `.*obs` has more than \d+ levels"):
        parse_sweep(sweep)


def _failed(run):
    return {**base_row(run), "status": "ok", "success_mean": 0.0}


def test_an_earlier_sweeps_rows_of_levels_run_again_decide_nothing(tmp_path):
    """Level 0 failed; 0.1 and 0.2 have an earlier sweep's skipped rows and run again now.
    0.2 waits for 0.1's new verdict instead of being skipped on the stale row."""
    sweep = parse_sweep(LADDER)
    runs = {run.levels["obs"]: run for run in sweep.runs if run.method == "baseline"}
    store = ResultsStore(tmp_path)
    store.write_row(_failed(runs[0.0]))
    for level in (0.1, 0.2, 0.3):
        store.write_row({**base_row(runs[level]), "status": SKIPPED, "error": "stale"})
    ladders = Ladders(sweep.runs, 2)
    again = [runs[0.1], runs[0.2], runs[0.3]]
    from collections import deque

    queue = deque(again)
    unsettled = {run.run_id for run in again}
    picked = _next_ready(queue, store, ladders, can_wait=True, unsettled=unsettled)
    assert picked == (runs[0.1], "run")
    # 0.1 in flight: 0.2 must wait for it (the stale row said "failed": it would be skipped)
    assert _next_ready(queue, store, ladders, can_wait=True, unsettled=unsettled) is None
    assert ladders.verdict(runs[0.2], store.read_row) == "skip"  # what the stale rows say
    # 0.1 fails now: 0 and 0.1 failed on every seed, so 0.2 is skipped for this sweep's reason
    store.write_row(_failed(runs[0.1]))
    unsettled.discard(runs[0.1].run_id)
    assert _next_ready(queue, store, ladders, can_wait=True, unsettled=unsettled) == (
        runs[0.2],
        "skip",
    )


def _save(root, run, spec):
    folder = root / "runs" / run.run_id / "ppo" / "simple_spread_v3_1"
    (folder / "simple_spread_v3").mkdir(parents=True)
    args = {"sweep_run": spec, "seed": run.seed}
    (folder / "simple_spread_v3" / "args.yml").write_text(yaml.safe_dump(args))
    (folder / "simple_spread_v3.zip").write_bytes(b"a model")


def test_only_a_save_of_the_runs_own_settings_is_resumed(tmp_path):
    run = parse_sweep(LADDER).runs[1]
    store = ResultsStore(tmp_path)
    _save(tmp_path, run, run.to_dict())
    origin, files = _resumable_save(store, run, Quiet())
    assert files["ppo/simple_spread_v3_1/simple_spread_v3.zip"] == b"a model"
    # a row deleted to redo the run with another budget: not the old model continued
    other = tmp_path / "other"
    _save(other, run, {**run.to_dict(), "budget": run.budget // 2})
    console = Quiet()
    assert _resumable_save(ResultsStore(other), run, console) is None
    assert "holds a run of other settings" in console.lines[0]
    assert list((other / "runs" / run.run_id).iterdir()) == []


def test_a_failed_run_tried_again_loses_its_stale_row_and_files(tmp_path):
    """Its stale row would otherwise keep a killed driver's next start from resuming the new
    attempt's saves, and its files would be taken for them."""
    run = parse_sweep(LADDER).runs[1]
    store = ResultsStore(tmp_path)
    _save(tmp_path, run, run.to_dict())
    store.write_row({**base_row(run), "error": "crashed"})
    assert _resumable_save(store, run, Quiet()) is None
    assert store.read_row(run.run_id) is None
    assert list((tmp_path / "runs" / run.run_id).iterdir()) == []
