"""Sweeps: definitions and their errors, sampling, metrics, and runs that give
the same numbers on 1 or 2 devices, for any chunk size, and after a SIGKILL.

The runs are ``jaxflight sweep`` subprocesses (forced host devices must be set
before JAX starts), sharing a persistent compilation cache so that the runs
of one program compile it once. Expected metric values are computed here by
hand from the saved states, not by the sweep code.
"""

from __future__ import annotations

import hashlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxflight import Status, cli
from jaxflight import sweep as sw
from jaxflight.sweep._run import metrics
from jaxflight.envelope import LIMITS, describe_limit

ROOT = Path(__file__).resolve().parent.parent
DEMO = ROOT / "sweeps" / "demo_gusty_approach.toml"
REFERENCE_SAMPLES = 160  # 10 chunks of 16: room to kill a run between its first and last chunk


@pytest.fixture(scope="module")
def env():
    """The environment of the subprocesses: this one's, as tests/conftest.py set it (its XLA
    flags and the session's persistent compilation cache, which the sweep notebook beside
    this module shares)."""
    assert os.environ.get("JAX_COMPILATION_CACHE_DIR"), "tests/conftest.py sets the session's compilation cache"
    return dict(os.environ)


def sweep_command(*args: str) -> list[str]:
    return [sys.executable, "-m", "jaxflight.cli", "sweep", *args, "--devices", "1"]  # the command's default: one per core


def tree_digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def reference(tmp_path_factory, env):
    """The demo sweep, 160 samples, uninterrupted, one device, the file's chunk size (16)."""
    out = tmp_path_factory.mktemp("runs") / "reference"
    done = subprocess.run(
        sweep_command(str(DEMO), "--out", str(out), "--samples", str(REFERENCE_SAMPLES)), env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "samples/s" in done.stderr and "left" in done.stderr  # the progress bar
    return out


# --- definitions and their errors ---------------------------------------------


def test_examples_load_and_plan():
    for path in sorted((ROOT / "sweeps").glob("*.toml")):
        sweep = sw.load_sweep(path)
        text = str(sw.plan(sweep))
        assert sweep.name in text and f"{sweep.n_chunks:,} chunks" in text and "device" in text
    approach = sw.load_sweep(ROOT / "sweeps" / "crosswind_approach.toml")
    # the same files ship with the package, found by name (pip users have no sweeps/ folder)
    shipped = sorted(p.stem for p in (ROOT / "sweeps").glob("*.toml"))
    assert sw.examples() == tuple(shipped)
    for name in shipped:
        found = sw.load_sweep(name)
        assert Path(found.source).parent != ROOT / "sweeps"  # the package's copy
        assert Path(found.source).read_text() == (ROOT / "sweeps" / f"{name}.toml").read_text()
    assert sw.load_sweep("crosswind_approach").digest == approach.digest
    with pytest.raises(sw.SweepConfigError, match="no shipped example of that name .*crosswind_approach"):
        sw.load_sweep("crosswind")
    from jaxflight.sweep import cli as sweep_cli

    help_text = sweep_cli.add_parser(__import__("argparse").ArgumentParser().add_subparsers()).format_help()
    assert all(name in help_text for name in shipped)
    assert approach.input("initial_gamma").a == pytest.approx(np.radians(-3.0))  # degrees only in the file
    speed = approach.input("wind_speed")
    assert (speed.kind, speed.a, speed.b) == ("uniform", 0.0, 15.0)


GOOD = """[sweep]
model = "point_mass"
samples = 10
duration = 2.0

[initial]
airspeed = 150.0
altitude = 1000.0

[wind]
speed = { distribution = "uniform", low = 0.0, high = 10.0 }

[maneuver]
kind = "schedule"
time = [0.0, 1.0]
phi_deg = [0.0, 10.0]
"""


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), start=1) if needle in line)


@pytest.mark.parametrize(
    "old, new, needle, words",
    [
        ('high = 10.0 }', 'high = 10.0', "speed = {", ["not valid TOML", "line"]),
        ("altitude = 1000.0", "altitude = 1000.0\nmach = 0.5", "mach =", ["[initial] mach", "unknown field", "airspeed"]),
        ("low = 0.0, high = 10.0", "low = -2.0, high = 10.0", "speed = {", ["[wind] speed", "bound -2 m/s", "[0, 200]"]),
        ("airspeed = 150.0", 'airspeed = "fast"', "airspeed =", ["[initial] airspeed", "number in m/s", "text"]),
        ("phi_deg = [0.0, 10.0]", "phi_deg = [0.0]", "phi_deg", ["[maneuver] phi_deg", "1 values for 2 times"]),
        ('kind = "schedule"', 'kind = "loop"', "kind =", ["[maneuver] kind", "unknown task 'loop'", "schedule"]),
        ("samples = 10", "samples = 0", "samples =", ["[sweep] samples", "within [1,"]),
        ("samples = 10", "samples = 10\nchunk_size = 100\nbatch = 30", "chunk_size =", ["[sweep] chunk_size", "multiple of batch (30)", "120"]),
        ('speed = { distribution = "uniform", low = 0.0, high = 10.0 }', 'speed = { distribution = "normal", mean = 5.0, std = 2.0 }',
         "speed = {", ["[wind] speed", "leaves the allowed range"]),
    ],
    ids=["malformed", "unknown-field", "negative-wind-bound", "wrong-type", "list-length", "unknown-task", "zero-samples",
         "chunk-not-a-multiple-of-batch", "normal-range"],
)  # fmt: skip
def test_bad_definitions_name_the_line_and_field(tmp_path, old, new, needle, words):
    text = GOOD.replace(old, new)
    assert text != GOOD
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(sw.SweepConfigError) as err:
        sw.load_sweep(path)
    message = str(err.value)
    assert str(path) in message
    for word in words:
        assert word in message, message
    if words[0] != "not valid TOML":  # tomllib gives its own position
        assert f"{path}:{line_of(text, needle)}:" in message


def test_the_good_definition_loads():
    sweep = sw.parse_sweep(GOOD, "good.toml")
    assert sweep.samples == 10 and sweep.n_steps == 200 and sweep.save_every == 10
    assert sweep.settings == ("linear", (0.0, 1.0), (("phi", False, (0.0, np.radians(10.0))),))


# --- sampling ------------------------------------------------------------------


def test_each_sample_draws_from_its_own_index():
    sweep = sw.load_sweep(DEMO)
    draw = jax.jit(jax.vmap(lambda i: sw.draw(sweep, i).inputs))
    batch, alone = draw(jnp.arange(3, 9)), draw(jnp.array([7]))
    for name in batch:
        np.testing.assert_array_equal(np.asarray(batch[name])[4], np.asarray(alone[name])[0])
    assert len(set(np.asarray(batch["wind_speed"]).tolist())) == 6
    speed = np.asarray(batch["wind_speed"])
    assert np.all((speed >= 0.0) & (speed <= 12.0))
    other = jax.jit(jax.vmap(lambda i: sw.draw(sweep.replace(seed=43), i).inputs))(jnp.arange(3, 9))
    assert not np.any(np.asarray(other["wind_speed"]) == speed)


# --- metrics from saved states ------------------------------------------------


def flight(h, x, load, envelope, status=Status.OK, status_time=np.nan, trim_status=Status.OK, limit=None):
    n = len(h)
    as_array = lambda v: jnp.asarray(np.asarray(v, float))  # noqa: E731
    return sw.Flight(
        time=as_array(np.arange(n) * 1.0), state={"x": as_array(x), "y": as_array(np.zeros(n)), "h": as_array(h)},
        load_factor=as_array(load), envelope=jnp.asarray(envelope, jnp.int32), status=jnp.int32(status),
        status_time=jnp.asarray(status_time, float), trim_status=jnp.int32(trim_status),
        limit=None if limit is None else jnp.asarray(limit, jnp.int32),
    )  # fmt: skip


def test_metrics_end_at_touchdown():
    # h crosses 0 between t = 2 s (h = 4) and t = 3 s (h = -12): at t = 2.25 s
    f = flight(
        h=[20.0, 12.0, 4.0, -12.0, -30.0], x=[0.0, 100.0, 200.0, 300.0, 400.0], load=[1.0, 1.2, 1.1, 5.0, 7.0], envelope=[0, 0, 0, 2, 2]
    )
    nominal = jnp.asarray([[0.0, 0.0], [90.0, 0.0], [180.0, 0.0], [270.0, 0.0], [360.0, 0.0]])
    m = jax.tree.map(np.asarray, metrics(f, nominal, 2))
    assert bool(m["touchdown"]) and float(m["end_time"]) == pytest.approx(2.25)
    assert float(m["final_x"]) == pytest.approx(225.0) and float(m["final_h"]) == pytest.approx(0.0, abs=1e-12)
    assert float(m["min_altitude"]) == 0.0
    assert float(m["max_deviation"]) == pytest.approx(20.0)  # at t = 2 s; not the 30 m and 40 m after touchdown
    assert float(m["peak_load_factor"]) == pytest.approx(1.2)  # the 5 g and 7 g below ground are not counted
    assert int(m["status"]) == Status.OK  # leaving the envelope below ground is not a failure
    np.testing.assert_array_equal(m["trajectory_h"], [20.0, 4.0, -30.0])


def test_metrics_status_is_the_first_problem_before_the_end():
    f = flight(h=[20.0, 19.0, 18.0, 17.0], x=[0.0] * 4, load=[1.0] * 4, envelope=[0, 0, 2, 2], status=Status.NONFINITE, status_time=3.0)
    m = metrics(f, jnp.zeros((4, 2)), 1)
    assert int(m["status"]) == Status.LEFT_ENVELOPE and float(m["status_time"]) == 2.0
    assert not bool(m["touchdown"]) and float(m["end_time"]) == 3.0 and float(m["min_altitude"]) == 17.0
    assert int(m["limit"]) == -1  # a task that does not say which limit
    f = flight(h=[20.0, 19.0, 18.0, 17.0], x=[0.0] * 4, load=[1.0] * 4, envelope=[0] * 4, trim_status=Status.NOT_CONVERGED)
    assert int(metrics(f, jnp.zeros((4, 2)), 1)["status"]) == Status.NOT_CONVERGED
    # the limit crossed first is named: alpha (5) at t = 2 s, then beta
    alpha, beta = 1 + LIMITS.index("alpha"), 1 + LIMITS.index("beta")
    f = flight(h=[20.0, 19.0, 18.0, 17.0], x=[0.0] * 4, load=[1.0] * 4, envelope=[0, 0, 2, 2], limit=[0, 0, alpha, beta])
    m = metrics(f, jnp.zeros((4, 2)), 1)
    assert int(m["status"]) == Status.LEFT_ENVELOPE and describe_limit(int(m["limit"])) == "alpha"
    f = flight(h=[20.0, 19.0, 18.0, 17.0], x=[0.0] * 4, load=[1.0] * 4, envelope=[0] * 4, limit=[0] * 4)
    assert int(metrics(f, jnp.zeros((4, 2)), 1)["limit"]) == 0


# --- runs ----------------------------------------------------------------------


@pytest.mark.slow
def test_reference_run_loads_in_sample_order(reference):
    results = sw.load(reference)
    np.testing.assert_array_equal(results["index"], np.arange(REFERENCE_SAMPLES))
    assert results["trajectory_h"].shape == (REFERENCE_SAMPLES, len(results.trajectory_time)) == (REFERENCE_SAMPLES, 61)
    assert results.unit("final_x") == "m" and results.unit("wind_direction_from") == "rad"
    assert np.mean(results["status"] == Status.OK) > 0.9 and np.mean(results["touchdown"]) > 0.5
    # the stored end point is the trajectory's, at the touchdown time, by hand
    k = int(np.argmax(results["touchdown"]))
    t = results.trajectory_time
    h, x = results["trajectory_h"][k], results["trajectory_x"][k]
    i = int(np.argmax(h <= 0.0))
    f = h[i - 1] / (h[i - 1] - h[i])
    assert results["end_time"][k] == pytest.approx(t[i - 1] + f * (t[i] - t[i - 1]), abs=0.3)  # 0.5-s points against 0.1-s states
    assert results["final_x"][k] == pytest.approx(x[i - 1] + f * (x[i] - x[i - 1]), abs=0.3 * 95.0)
    summary = (reference / "summary.json").read_text()
    assert '"semi_axes_95"' in summary
    assert (reference / "endpoints.png").stat().st_size > 10_000 and (reference / "envelope.png").stat().st_size > 10_000


@pytest.mark.slow
def test_same_numbers_on_1_and_2_devices_and_for_two_chunk_sizes(reference, tmp_path, env):
    # two devices, as the command sets them before JAX starts (one per core by default; each
    # device compiles its own program, the test's main cost): chunks of 16 give each device two
    # calls of 4, chunks of 12 give one device two calls and the other one
    script = f"""
import sys
import numpy as np
from jaxflight import cli

assert "jax" not in sys.modules
assert cli.main(["sweep", {str(DEMO)!r}, "--dry-run", "--devices", "2"]) == 0  # starts JAX with 2 host devices
import jax

assert jax.device_count() == 2, jax.devices()
flown, put = set(), jax.device_put

def recording(x, device=None, *args, **kwargs):  # which devices get calls with samples (not only padding)
    if isinstance(x, np.ndarray) and x.dtype == np.int32 and (x >= 0).any():
        flown.add(device.id)
    return put(x, device, *args, **kwargs)

jax.device_put = recording
for chunk in ("16", "12"):
    assert cli.main(["sweep", {str(DEMO)!r}, "--out", {str(tmp_path)!r} + "/c" + chunk, "--samples", "48", "--chunk-size", chunk, "--devices", "2"]) == 0
print(sorted(flown))
"""  # fmt: skip
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "over 2 device(s)" in done.stderr
    assert done.stdout.splitlines()[-1] == "[0, 1]"  # both devices flew samples
    want, c16, c12 = sw.load(reference), sw.load(tmp_path / "c16"), sw.load(tmp_path / "c12")
    assert set(c16) == set(c12) == set(want)
    # bit for bit: every sample is flown by the same program at the same row (sweeps/demo: batch 4)
    for name in want:
        np.testing.assert_array_equal(c12[name], c16[name], err_msg=f"{name}: chunk sizes 12 and 16 on 2 devices")
        np.testing.assert_array_equal(c16[name], want[name][:48], err_msg=f"{name}: 1 and 2 devices")
    # the drawn inputs do not depend on the devices at all
    for name in [n for n in want if n.startswith(("initial_", "wind_", "params_", "turbulence_"))]:
        np.testing.assert_array_equal(c16[name], want[name][:48])
    for name in want.nominal:
        np.testing.assert_array_equal(c12.nominal[name], c16.nominal[name])
        np.testing.assert_array_equal(c16.nominal[name], want.nominal[name])


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_two_processes_give_the_numbers_of_one(reference, tmp_path, env):
    """Several hosts, as jax.distributed runs them, here two processes on this
    machine (one CPU device each): each flies its device's calls, process 0
    writes; the files hold the numbers of the one-process reference."""
    out = tmp_path / "two"
    port = _free_port()
    processes = [
        subprocess.Popen(
            sweep_command(str(DEMO), "--out", str(out), "--samples", "48", "--chunk-size", "12", "--coordinator", f"localhost:{port}",
                          "--num-processes", "2", "--process-id", str(i)),
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        for i in range(2)
    ]
    outputs = [p.communicate(timeout=600) for p in processes]
    assert [p.returncode for p in processes] == [0, 0], [o[1][-2000:] for o in outputs]
    assert "over 2 device(s)" in outputs[0][1] and "process 1 of 2 done" in outputs[1][0]
    got, want = sw.load(out), sw.load(reference)
    for name in want:
        np.testing.assert_array_equal(got[name], want[name][:48], err_msg=f"{name}: two processes and one")
    for name in want.nominal:
        np.testing.assert_array_equal(got.nominal[name], want.nominal[name])


def test_distributed_options_must_come_together(capsys):
    assert cli.main(["sweep", str(DEMO), "--out", "x", "--coordinator", "localhost:1234"]) == 2
    assert "give all of --coordinator, --num-processes and --process-id" in capsys.readouterr().err
    assert cli.main(["sweep", str(DEMO), "--out", "x", "--coordinator", "localhost:1", "--num-processes", "2", "--process-id", "2"]) == 2
    assert "--process-id must be 0 to 1" in capsys.readouterr().err


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_same_files(reference, tmp_path, env):
    out = tmp_path / "killed"
    command = sweep_command(str(DEMO), "--out", str(out), "--samples", str(REFERENCE_SAMPLES))
    process = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    first = out / "chunks" / "chunk_000000.npz"
    deadline = time.monotonic() + 300.0
    while not first.exists() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.002)
    process.send_signal(signal.SIGKILL)
    assert process.wait() == -signal.SIGKILL
    done = sorted(p.name for p in (out / "chunks").glob("chunk_*.npz"))
    assert 1 <= len(done) < REFERENCE_SAMPLES // 16, "the kill came after the sweep had finished"
    with pytest.raises(sw.SweepFolderError, match="unfinished"):
        sw.load(out)
    partial = sw.load(out, partial=True)
    np.testing.assert_array_equal(partial["index"], np.arange(16 * len(done)))
    # resuming needs --resume; then it flies only what is missing
    again = subprocess.run(command, env=env, capture_output=True, text=True)
    assert again.returncode == 2 and "--resume" in again.stderr
    resumed = subprocess.run(command + ["--resume"], env=env, capture_output=True, text=True)
    assert resumed.returncode == 0, resumed.stderr
    assert f"({len(done)} chunks already done)" in resumed.stderr
    assert not list(out.rglob(".*tmp*"))
    want, got = tree_digest(reference), tree_digest(out)
    results_files = [name for name in want if name.startswith("chunks/") or name == "nominal.npz"]
    assert len(results_files) == REFERENCE_SAMPLES // 16 + 1
    assert {name: got.get(name) for name in results_files} == {name: want[name] for name in results_files}


@pytest.mark.slow
def test_errors_leave_existing_results_untouched(reference, tmp_path, capsys):
    before = tree_digest(reference)
    other = sw.load_sweep(DEMO).replace(samples=REFERENCE_SAMPLES, seed=1)
    with pytest.raises(sw.SweepFolderError, match="another sweep: .*seed 42 there, 1 here"):
        sw.run(other, reference)
    with pytest.raises(sw.SweepFolderError, match="this sweep in float64, not float32"):  # names the dtype, not two hashes
        sw.run(sw.load_sweep(DEMO).replace(samples=REFERENCE_SAMPLES, dtype="float32"), reference, resume=True)
    with pytest.raises(sw.SweepFolderError, match="already holds results of this sweep"):
        sw.run(sw.load_sweep(DEMO).replace(samples=REFERENCE_SAMPLES), reference)
    with pytest.raises(sw.SweepFolderError, match=f"samples = {REFERENCE_SAMPLES}"):
        sw.run(sw.load_sweep(DEMO).replace(samples=100), reference, resume=True)
    bad = {
        "malformed": DEMO.read_text().replace("samples = 200", "samples = "),
        "unknown": DEMO.read_text().replace("[initial]", "[initial]\nflaps = 1"),
        "negative": DEMO.read_text().replace("low = 0.0, high = 12.0", "low = -1.0, high = 12.0"),
    }
    for name, text in bad.items():
        path = tmp_path / f"{name}.toml"
        path.write_text(text)
        assert cli.main(["sweep", str(path), "--out", str(reference), "--resume"]) == 2
        assert str(path) in capsys.readouterr().err
    assert tree_digest(reference) == before


@pytest.mark.slow
def test_worst_samples_flown_again_as_a_tacview_replay(reference, tmp_path):
    """The worst samples (by hand: the largest max_deviation) flown again whole give the stored
    trajectory points, and the replay file holds them and the nominal flight, read back by an
    independent ACMI parser; each sample's track ends at its touchdown."""
    from pyacmi import Acmi

    results = sw.load(reference)
    sweep = sw.load_sweep(DEMO).replace(samples=REFERENCE_SAMPLES)
    by_hand = np.argsort(results["max_deviation"])[::-1][:3]
    np.testing.assert_array_equal(sw.worst_samples(results, 3), results["index"][by_hand])
    path = sw.write_worst_acmi(sweep, reference, 3, path=tmp_path / "worst.acmi")
    flights = sw.replay(sweep, results["index"][by_hand])
    every = sweep.trajectory_every
    for k, row in enumerate(by_hand):  # the same flights as the sweep's, to round-off
        for name in ("x", "y", "h"):
            np.testing.assert_allclose(flights.state[name][k][::every], results[f"trajectory_{name}"][row], rtol=0, atol=1e-6)
    acmi = Acmi()
    acmi.load_acmi(filepath=str(path))
    names = sorted(o.name for o in acmi.objects.values())
    assert names[0] == "nominal (calm air)" and len(names) == 4
    assert all(f"sample {results['index'][row]}: max_deviation " in " ".join(names) for row in by_hand)
    first = next(o for o in acmi.objects.values() if o.name.startswith(f"sample {results['index'][by_hand[0]]}:"))
    end = float(results["end_time"][by_hand[0]])
    assert first.altitude(0.0) == pytest.approx(float(flights.state["h"][0][0]), abs=0.01)
    dt_saved = sweep.sample_interval
    assert first.removed_at is not None and end - dt_saved <= first.removed_at <= end + 1e-5  # the last state before touchdown
    # the command: a finished folder resumed flies nothing more, then writes DIR/worst.acmi
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(reference, copy)
    assert cli.main(["sweep", str(DEMO), "--out", str(copy), "--resume", "--samples", str(REFERENCE_SAMPLES),
                     "--acmi-worst", "3"]) == 0  # fmt: skip
    assert (copy / "worst.acmi").read_text() == path.read_text()
    with pytest.raises(sw.SweepFolderError, match="another sweep"):
        sw.write_worst_acmi(sweep.replace(seed=1), reference, 3, path=tmp_path / "other.acmi")
    with pytest.raises(ValueError, match="sample index 160 is not in this sweep"):
        sw.replay(sweep, [160])


def test_a_chunk_smaller_than_the_files_batch(capsys):
    """A --chunk-size below the file's batch (2,048 where the file sets none) makes the batch the
    chunk size, as in a file (it failed: "must be a multiple of batch (2048)"); --batch sets it."""
    approach = str(ROOT / "sweeps" / "crosswind_approach.toml")  # chunk_size 4096, no batch
    assert cli.main(["sweep", approach, "--dry-run", "--chunk-size", "1000"]) == 0
    assert "10 chunks of 1,000 in calls of 1,000" in capsys.readouterr().out
    assert cli.main(["sweep", approach, "--dry-run", "--chunk-size", "3000", "--batch", "1000"]) == 0
    assert "4 chunks of 3,000 in calls of 1,000" in capsys.readouterr().out
    assert cli.main(["sweep", approach, "--dry-run", "--batch", "1024"]) == 0
    assert "3 chunks of 4,096 in calls of 1,024" in capsys.readouterr().out
    assert cli.main(["sweep", approach, "--dry-run", "--chunk-size", "3000"]) == 2
    assert "give --chunk-size 4096 or a --batch that divides 3000" in capsys.readouterr().err


def test_cli_dry_run_prints_the_plan(capsys):
    assert cli.main(["sweep", str(DEMO), "--dry-run", "--samples", "1000", "--chunk-size", "100"]) == 0
    out = capsys.readouterr().out
    assert "1,000 samples" in out and "10 chunks of 100" in out and "turbulence: Dryden" in out and "wind_speed" in out
    assert cli.main(["sweep", str(DEMO)]) == 2
    assert "--out" in capsys.readouterr().err


# --- the closed-loop task ------------------------------------------------------

AUTOPILOT = """[sweep]
model = "point_mass"
samples = 2
chunk_size = 2
seed = 3
duration = 12.0
dt = 0.01

[initial]
airspeed = 200.0
altitude = 3000.0
heading_deg = 0.0

[wind]
speed = { distribution = "uniform", low = 0.0, high = 10.0 }
direction_from_deg = 90.0

[maneuver]
kind = "autopilot"
time = [0.0, 2.0]
heading_deg = [0.0, 20.0]
delta_altitude = [0.0, 0.0]

[output]
sample_interval = 0.1
trajectory_interval = 1.0
"""


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("delta_altitude = [0.0, 0.0]", "delta_altitude = [0.0, 0.0]\nthrust = [1e4, 1e4]\nspeed = [200.0, 200.0]",
         ["[maneuver] thrust", "speed command", "not both"]),
        ("delta_altitude = [0.0, 0.0]", "delta_altitude = [0.0, 0.0]\nphi_deg = [0.0, 10.0]", ["[maneuver] phi_deg", "heading loop"]),
        ("delta_altitude = [0.0, 0.0]", "delta_altitude = [0.0, 0.0]\ntrack_sideslip = true", ["track_sideslip", "track command"]),
        ("delta_altitude = [0.0, 0.0]", "delta_altitude = [0.0, 0.0]\nbank_deg = [0.0, 0.0]", ["[maneuver] bank_deg", "unknown field"]),
        ("delta_altitude = [0.0, 0.0]", "delta_altitude = [0.0, 0.0]\nspeed = [200.0, -5.0]", ["[maneuver] speed", "> 0 m/s"]),
        ("[maneuver]", "[params]\ntau_alpha = 0.4\n\n[maneuver]", ["[params] tau_alpha", "unknown field", "xcg"]),
    ],
    ids=["speed-and-thrust", "heading-and-bank", "track-sideslip-alone", "unknown-command", "negative-speed", "pm-param-on-rb"],
)  # fmt: skip
def test_bad_autopilot_definitions(old, new, words):
    text = AUTOPILOT.replace(old, new)
    if "xcg" in words:
        text = text.replace('model = "point_mass"', 'model = "rigid_body"')
    assert text != AUTOPILOT
    with pytest.raises(sw.SweepConfigError) as err:
        sw.parse_sweep(text, "ap.toml")
    for word in words:
        assert word in str(err.value), str(err.value)


def _fly_sweep(text: str, tmp_path) -> sw.Results:
    sweep = sw.parse_sweep(text, "ap.toml")
    sw.run(sweep, tmp_path / "out")
    return sweep, sw.load(tmp_path / "out")


@pytest.mark.slow
def test_autopilot_task_flies_what_fly_point_mass_flies(tmp_path):
    """The task's shared schedule plus per-sample trim offsets against a schedule
    built with autopilot.schedule() for that sample's trim and flown directly."""
    from jaxflight import Wind, autopilot
    from jaxflight import point_mass as pm

    jax.config.update("jax_enable_x64", True)
    sweep, res = _fly_sweep(AUTOPILOT, tmp_path)
    assert list(res["status"]) == [Status.OK, Status.OK]
    for k in range(2):
        speed = float(res["wind_speed"][k])  # from the east: blowing towards the west
        wind = Wind.constant(north=0.0, east=-speed, down=0.0)
        params = pm.default_params(tables="wind")  # what the point-mass tasks fly (their table factors scale C_L, C_D, C_C)
        trim = pm.trim(params, 200.0, 3000.0, gamma=0.0, heading=0.0, wind=wind)
        gains = autopilot.default_gains()
        s = autopilot.schedule(
            12.0, 0.01, alpha=float(trim.command.alpha), beta=float(trim.command.beta), speed=float(trim.state.V),
            altitude=3000.0, altitude_hold=1.0, heading=[(0.0, 0.0), (2.0, np.radians(20.0))], heading_hold=1.0,
        )  # fmt: skip
        ap = autopilot.zero_autopilot_state(jnp.float64).replace(heading_int=trim.command.phi / gains.k_psi_i)
        direct = autopilot.fly_point_mass(params, gains, trim.state, s, autopilot=ap, wind=wind, dt=0.01)
        for name in ("x", "y", "h", "psi", "V"):
            np.testing.assert_allclose(res[f"final_{name}"][k], getattr(direct.path, name)[-1], rtol=1e-9, atol=1e-6)
    # the turn is under way; the altitude loop's transient in it is some 16 m
    assert np.all(np.degrees(res["final_psi"]) > 15.0) and np.all(np.abs(res["final_h"] - 3000.0) < 30.0)


@pytest.mark.slow
def test_rigid_body_autopilot_task_holds_its_trim_in_a_crosswind(tmp_path):
    """Trimmed, turned to the heading and given the wind, the F-16 flies on
    straight and level under its autopilots: a crosswind moves it by the wind."""
    text = AUTOPILOT.replace('model = "point_mass"', 'model = "rigid_body"').replace("duration = 12.0", "duration = 4.0")
    text = text.replace("[maneuver]", '[params]\nxcg = { distribution = "uniform", low = 0.3, high = 0.4 }\n\n[maneuver]')
    text = text.replace("heading_deg = [0.0, 20.0]", "heading_deg = [0.0, 0.0]").replace("heading_deg = 0.0", "track_deg = 0.0")
    sweep, res = _fly_sweep(text, tmp_path)
    assert list(res["status"]) == [Status.OK, Status.OK] and list(res["limit"]) == [0, 0]
    assert len(set(np.round(res["params_xcg"], 6))) == 2
    # the ground track starts north (heading into the wind) and the course loop holds it
    np.testing.assert_allclose(res["final_y"], 0.0, atol=1.0)
    np.testing.assert_allclose(res["final_h"], 3000.0, atol=0.5)
    np.testing.assert_allclose(res["final_x"], np.sqrt(200.0**2 - res["wind_speed"] ** 2) * 4.0, rtol=2e-3)
    # the drawn xcg reaches the aircraft: each flies at the alpha of its own calm-air trim
    # with that cg (air-relative, a constant wind changes nothing), found here by f16.trim
    from jaxflight import f16

    params = f16.default_params()
    trims = [float(f16.air_data(params, f16.trim(params.replace(xcg=float(x)), 200.0, 3000.0).state).alpha) for x in res["params_xcg"]]
    assert abs(trims[0] - trims[1]) > 1e-4  # the two cg positions trim apart by more than the tolerance below
    np.testing.assert_allclose(res["final_alpha"], trims, atol=2e-5)


# ---- point-mass tables from a calibration file -------------------------------------------------

_FILE_SWEEP = """
[sweep]
name = "from_a_file"
model = "point_mass"
samples = 2
duration = 6.0
dt = 0.02
batch = 2
chunk_size = 2
[initial]
airspeed = 180.0
altitude = 2500.0
[params]
mass = {{ distribution = "uniform", low = 9000.0, high = 9500.0 }}
{extra}
[maneuver]
kind = "schedule"
tables = "{tables}"
time = [0.0, 2.0, 6.0]
delta_phi_deg = [0.0, 20.0, 20.0]
"""


def _one_condition_file(path: Path, altitude=3000.0, airspeed=200.0, tau_scale=1.0) -> Path:
    from jaxflight import point_mass as pm

    p = pm.calibrated_params(altitude, airspeed)
    p = p.replace(tau_alpha=p.tau_alpha * tau_scale)
    return pm.save_calibration(path, [pm.condition_record(p, altitude, airspeed, {"test": "one condition"})])


def _shipped_grid(tmp_path) -> Path:
    """A copy of the shipped calibration schedule (1-9 km x 150-250 m/s) as grid.json in ``tmp_path``."""
    path = tmp_path / "grid.json"
    path.write_bytes((ROOT / "jaxflight" / "data" / "point_mass_calibration.json").read_bytes())
    return path


def test_a_one_condition_calibration_file_flies_its_params(tmp_path):
    """The sweep's flight with a calibration file's tables against the trim and rollout computed
    here from the file's params (loaded by point_mass.load_params)."""
    from jaxflight import point_mass as pm

    _one_condition_file(tmp_path / "cal.json")
    (tmp_path / "s.toml").write_text(_FILE_SWEEP.format(tables="cal.json", extra=""))
    sweep = sw.load_sweep(tmp_path / "s.toml")  # the path is taken from the sweep file's folder
    assert sweep.settings[3] == "file" and sweep.settings[4] == str((tmp_path / "cal.json").resolve())
    sample = sw.draw(sweep, jnp.asarray(1))
    flight = jax.jit(lambda s: sw.fly(sweep, s))(sample)
    params = pm.load_params(tmp_path / "cal.json", dtype=jnp.float64).replace(mass=sample.inputs["params_mass"])
    trim = pm.trim(params, 180.0, 2500.0)

    def command(t, state):
        del state
        c = trim.command
        return c.replace(phi=c.phi + jnp.interp(t, jnp.array([0.0, 2.0, 6.0]), jnp.radians(jnp.array([0.0, 20.0, 20.0]))))

    traj = pm.simulate(params, trim.state, command, n_steps=300, dt=0.02, save_every=sweep.save_every, check_envelope=False)
    for k in ("x", "y", "h", "phi", "V"):
        np.testing.assert_allclose(flight.state[k], getattr(traj.state, k), rtol=1e-12, atol=1e-9)
    assert float(flight.state["phi"][-1]) > np.radians(15.0)  # the bank step was flown
    # the same through schedule_settings, and the data's digest is in the sweep's identity
    built = sw.schedule_settings([0.0, 2.0, 6.0], {"phi": np.radians([0.0, 20.0, 20.0])}, tables=tmp_path / "cal.json")
    assert built[3:] == sweep.settings[3:]
    _one_condition_file(tmp_path / "cal.json", tau_scale=1.5)
    assert sw.load_sweep(tmp_path / "s.toml").digest != sweep.digest
    from jaxflight.sweep import _point_mass

    _point_mass._file_params.cache_clear()  # as in a new process: a process keeps the params it has read
    with pytest.raises(ValueError, match="changed since the sweep was read"):
        sw.fly(sweep, sample)


def test_the_shipped_schedule_as_a_file_flies_as_the_scheduled_tables(tmp_path):
    _shipped_grid(tmp_path)
    flights = {}
    for name, tables in (("file", str(tmp_path / "grid.json")), ("shipped", "scheduled")):
        sweep = sw.parse_sweep(_FILE_SWEEP.format(tables=tables, extra=""))
        flights[name] = jax.jit(lambda s, sweep=sweep: sw.fly(sweep, s))(sw.draw(sweep, jnp.asarray(0)))
    for k in ("x", "y", "h", "V"):
        np.testing.assert_array_equal(flights["file"].state[k], flights["shipped"].state[k])


@pytest.mark.parametrize(
    "tables, extra, words",
    [
        ("missing.json", "", ["s.toml:18: [maneuver] tables", "no such calibration file"]),
        ("cal.txt", "", ["s.toml:18: [maneuver] tables", "calibration file's path (.json"]),
        ("bad.json", "", ["s.toml:18: [maneuver] tables", "not valid JSON"]),
        ("grid.json", 'tau_phi = { distribution = "uniform", low = 0.3, high = 0.5 }', ["[params] tau_phi", "cannot be dispersed"]),
        ("row.json", "", ["s.toml:18: [maneuver] tables", "1 altitude(s) x 2 airspeed(s)", "at least 2 of each"]),
    ],
)
def test_bad_calibration_files_name_the_line_and_field(tmp_path, tables, extra, words):
    from jaxflight import point_mass as pm

    (tmp_path / "bad.json").write_text('{"format": ')
    _shipped_grid(tmp_path)
    row = [pm.condition_record(pm.calibrated_params(3000.0, v), 3000.0, v, {"test": "no grid"}) for v in (200.0, 250.0)]
    pm.save_calibration(tmp_path / "row.json", row)
    (tmp_path / "s.toml").write_text(_FILE_SWEEP.format(tables=tables, extra=extra))
    with pytest.raises(sw.SweepConfigError) as err:
        sw.load_sweep(tmp_path / "s.toml")
    for w in words:
        assert w in str(err.value), str(err.value)


def test_a_calibration_grid_refuses_a_start_outside_it(tmp_path):
    _shipped_grid(tmp_path)
    text = _FILE_SWEEP.format(tables=str(tmp_path / "grid.json"), extra="").replace("altitude = 2500.0", "altitude = 250.0")
    with pytest.raises(sw.SweepConfigError, match="250 m is outside the grid"):
        sw.parse_sweep(text)
    _one_condition_file(tmp_path / "one.json")  # one condition: held wherever the flight goes
    assert sw.parse_sweep(text.replace(str(tmp_path / "grid.json"), str(tmp_path / "one.json"))).settings[3] == "file"
