"""The overhead of shipping a paper-sized navigation run folder through Ray (docs/sweeps.md,
"Running on a cluster"): a run folder of docs/results/sweep_cn rebuilt at full size (a real
paper_cn model zip for each zip the run keeps, 270 kB of TensorBoard events, what a 3M
agent-step run writes) is packed on one node and returned to the driver on another, written
into a sweep folder, and put into / taken from the sweep's inbox; medians of 7.

Usage: ``python benchmarks/ship_overhead.py ADDRESS`` with a Ray cluster of two nodes (e.g.
two ``ray start`` on one machine, each with its own ``--temp-dir``); the task is pinned to the
node the driver is not on.
"""

import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import ray
from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

from sb3_robust_cl.run.remote import RunInbox, store_run_files
from sb3_robust_cl.run.results import ResultsStore
from sb3_robust_cl.run.shipping import bundle_bytes, pack_folder

DOCS = Path(__file__).resolve().parent.parent / "docs" / "results"
SRC = DOCS / "sweep_cn" / "runs"
ZIP = (
    DOCS
    / "like_for_like/paper_cn/runs/simple_spread_v3-pretrain-seed0/ppo/simple_spread_v3_1"
    / "simple_spread_v3.zip"
)
EVENTS = os.urandom(270_000)  # the cost of shipping bytes does not depend on what they say
base = Path(tempfile.mkdtemp(prefix="shipbench-"))


def build(run_id, tb_bytes):
    dest = base / "src" / run_id
    shutil.copytree(SRC / run_id, dest)
    run = dest / "ppo" / "simple_spread_v3_1"
    zipdata = ZIP.read_bytes()
    (run / "simple_spread_v3.zip").write_bytes(zipdata)
    for npz in (
        (run / "curriculum").glob("*_vecnormalize.npz") if (run / "curriculum").is_dir() else []
    ):
        (run / "curriculum" / (npz.name[: -len("_vecnormalize.npz")] + ".zip")).write_bytes(zipdata)
    tb = dest / "tb" / "simple_spread_v3" / "PPO_1"
    tb.mkdir(parents=True)
    (tb / "events.out.tfevents.0").write_bytes(EVENTS[:tb_bytes])
    return dest


ray.init(address=sys.argv[1], log_to_driver=False)
here = ray.get_runtime_context().get_node_id()
other = next(n["NodeID"] for n in ray.nodes() if n["Alive"] and n["NodeID"] != here)
pin = NodeAffinitySchedulingStrategy(other, soft=False)


@ray.remote(num_cpus=1)
def ship(folder):
    t = time.perf_counter()
    files = pack_folder(Path(folder))
    return files, time.perf_counter() - t


@ray.remote(num_cpus=1)
def noop(folder):
    return {}, 0.0


inbox = (
    ray.remote(num_cpus=0)(RunInbox)
    .options(scheduling_strategy=NodeAffinitySchedulingStrategy(here, soft=True))
    .remote()
)


@ray.remote(num_cpus=1)
def put(folder, inbox):
    files = pack_folder(Path(folder))
    t = time.perf_counter()
    ray.get(inbox.put.remote("r", folder, files))
    return time.perf_counter() - t


store = ResultsStore(base / "sweep")
# a 3M-step baseline (~270 kB of events) and a curriculum with 3 mastered checkpoints
for run_id, tb in (
    ("simple_spread_v3-baseline-obs0.1-seed0", 270_000),
    ("simple_spread_v3-curriculum-action-skip-seed0", 270_000),
):
    folder = str(build(run_id, tb))
    ray.get(noop.options(scheduling_strategy=pin).remote(folder))
    rows = []
    for _ in range(7):
        t0 = time.perf_counter()
        ray.get(noop.options(scheduling_strategy=pin).remote(folder))
        empty = time.perf_counter() - t0
        t0 = time.perf_counter()
        files, packed = ray.get(ship.options(scheduling_strategy=pin).remote(folder))
        got = time.perf_counter() - t0
        t1 = time.perf_counter()
        store_run_files(store, run_id, folder, files)
        wrote = time.perf_counter() - t1
        putt = ray.get(put.options(scheduling_strategy=pin).remote(folder, inbox))
        t2 = time.perf_counter()
        taken = ray.get(inbox.take.remote())
        take = time.perf_counter() - t2
        rows.append((got - empty, packed, wrote, putt, take))
    med = [statistics.median(c) for c in zip(*rows)]
    print(
        f"{run_id}: {len(files)} files, {bundle_bytes(files):,} bytes; median of 7: ship (task result minus an empty task's) {med[0] * 1000:.0f} ms "
        f"(of which packing {med[1] * 1000:.0f} ms), driver write {med[2] * 1000:.0f} ms, periodic save to the inbox {med[3] * 1000:.0f} ms, driver take {med[4] * 1000:.0f} ms"
    )
ray.shutdown()
shutil.rmtree(base)
