"""Simulated-robot benchmark: plant step rates per scene and on the fine mesh, sensor cost.

Run:  .venv/bin/python benchmarks/bench_plant.py [--quick] [--steps N] [--repeats R] [--json]
          [--only scenes|diamond]

Measures:

* per scene (Trunk, Finger, Diamond): the simulated robot of the scene *without* its
  ``[plant]`` table (the documented defaults, docs/plant.md) stepping through the commands a
  closed-loop run on the scene's default path sent (controller 2 with the robot-increment
  feed-forward, recorded once per scene on the scene's own simulated robot and replayed to
  every row), beside baselines measured in the same run: the same plant with plain Newton
  (a fresh factor every iteration, no predictor), with the other factor policies, and the
  plant of the scene's own table where it has one (the Diamond's fine mesh) or had one (the
  Trunk's former table: corotational, attachments moved along the trunk, Newton). CPU time
  per send (`time.process_time`), medians and means; the settle (building the robot) in
  CPU seconds; every row's effector against a tightly converged reference (Newton, rtol
  1e-9) on the same plant.

and, on the built-in Diamond:

* plant step rate: `SimulatedRobot.send` (servos + one quasi-static FEM solve + the sensor)
  along two command streams: *open loop*, the commands that make the model follow a circle
  (radius 10 mm, 191 steps per period, 10 mm above rest, approached over 20 steps), smooth;
  and *closed loop*, the commands the paper's closed loop sent the default plant on the same
  circle with its σ = 0.1 mm sensor (recorded once, replayed to every row), which carry
  the sensor noise back into the cables. The default plant (fine mesh, 29,752 tets,
  Neo-Hookean) beside baselines measured in the same run: the
  same plant on the model's coarse mesh (4,116 tets), and the fine plant with other solver
  settings. Every row's effector is compared with a tightly converged
  reference (Newton with a fresh tangent every iteration, rtol 1e-9): the fast settings
  must not change the answer.
* sensor cost per frame: the ideal sensor (noise, latency, losses) and the camera sensor
  (render 4 VGA images + detect, match, triangulate, track), on the plant's true effector
  path; ratio camera / ideal.

Timings are medians (and means) over steps and repeats, wall clock, one factor thread (the
background rows factorise on a second thread).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # one core, before NumPy loads BLAS

import argparse  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from rich.console import Console  # noqa: E402
from rich.table import Table  # noqa: E402

import softservo  # noqa: E402
from softservo.control import Circle, ControllerConfig, ServoLoop, make_controller  # noqa: E402
from softservo.experiments import ExperimentSpec, RunLog, run_experiment  # noqa: E402
from softservo.experiments.mismatch import open_loop_commands  # noqa: E402
from softservo.plant import Sensor, make_simulated_robot  # noqa: E402

console = Console(width=120)

# name -> (overrides of [plant], repeats factor); the first is the default plant
# background is faster but not repeatable: which factor a solve uses depends on thread timing
PLANT_ROWS = {
    "default (fine, reuse + predictor, rtol 1e-5)": {},
    "fine, rtol 1e-6": {"rtol": 1e-6},
    "fine, reuse, no predictor": {"predictor_order": 0},
    "fine, every_step + predictor": {"factor_policy": "every_step"},
    "fine, background + predictor": {"factor_policy": "background"},
    "fine, Newton (every_iteration, no predictor)": {
        "factor_policy": "every_iteration",
        "predictor_order": 0,
    },
    "baseline: coarse mesh (default settings)": {"mesh": "diamond.vtu"},
}
REFERENCE = {"factor_policy": "every_iteration", "predictor_order": 0, "rtol": 1e-9}


#: Scene rows: name -> (scene variant, [plant] overrides). "defaults": the scene without its
#: [plant] table; "table": with it. The first row of a scene is its defaults' plant.
NEWTON = {"factor_policy": "every_iteration", "predictor_order": 0}
SCENE_ROWS = {
    "defaults (the model's policy)": ("defaults", {}),
    "defaults, reuse": ("defaults", {"factor_policy": "reuse"}),
    "defaults, every_step": ("defaults", {"factor_policy": "every_step"}),
    "baseline: defaults, Newton, no predictor": ("defaults", NEWTON),
}
EXTRA_ROWS = {
    "trunk": {
        "baseline: former plant table": (
            "defaults",
            {"law": "corotational", "attach_offset": [0.0, 0.0, 1.0]},
        ),
    },
    "diamond": {"the scene's plant table (fine mesh)": ("table", {})},
}
SCENE_REFERENCE = {**NEWTON, "rtol": 1e-9}


def scene_variants(name):
    """The built-in scene with its [plant] table ("table") and without it ("defaults")."""
    scene = softservo.find_scene(name)
    return {"table": scene, "defaults": replace(scene, plant={})}


def run_commands(scene, steps):
    """The robot commands of a closed-loop run on the scene's default path and plant."""
    spec = ExperimentSpec(
        controller="closed-loop",
        steps=steps,
        config=ControllerConfig(model_feedforward="robot-increment"),
    )
    with tempfile.TemporaryDirectory() as out:
        result = run_experiment(spec, scene, Path(out) / "run", progress=False, plots=False)
        if result.error:
            raise RuntimeError(f"{scene.name}: the recording run failed: {result.error}")
        return np.array(RunLog.read(Path(out) / "run")["delta_a"])


def replay(scene, plant_overrides, commands):
    """Settle CPU time, per-send CPU times, FEM counts and the effector path of one plant."""
    overrides = {"plant": plant_overrides, "sensor": {"noise": 0.0}}
    c0 = time.process_time()
    robot = make_simulated_robot(scene, overrides=overrides)
    settle = time.process_time() - c0
    times, iterations, factorizations, path = [], [], [], []
    for cmd in commands:
        t0 = time.process_time()
        robot.send(cmd)
        times.append(time.process_time() - t0)
        stats = robot.plant.robot.stats
        iterations.append(stats.iterations)
        factorizations.append(stats.factorizations)
        path.append(robot.truth().effector)
    return {
        "settle_s": settle,
        "settle_load_steps": robot.plant.robot.settle_steps,
        "law": robot.plant.scene.law,
        "policy": robot.plant.robot.workspace.settings.factor_policy,
        "median_ms": 1e3 * float(np.median(times)),
        "mean_ms": 1e3 * float(np.mean(times)),
        "steps_per_s": 1.0 / float(np.median(times)),
        "iterations": float(np.mean(iterations)),
        "factorizations": float(np.mean(factorizations)),
        "path": np.array(path),
    }


def bench_scenes(names, steps):
    """Per scene: rows by plant, the defaults' first; Newton baselines in the same run."""
    out = {}
    for name in names:
        variants = scene_variants(name)
        console.print(f"[dim]{name}: recording {steps} closed-loop commands[/dim]")
        commands = run_commands(variants["table"], steps)
        references = {}
        rows = {}
        for row, (variant, overrides) in {**SCENE_ROWS, **EXTRA_ROWS.get(name, {})}.items():
            console.print(f"[dim]{name}: {row}[/dim]")
            r = replay(variants[variant], overrides, commands)
            key = (variant, json.dumps({k: v for k, v in overrides.items() if k in PLANT_KEYS}))
            if key not in references:
                ref = {**{k: v for k, v in overrides.items() if k in PLANT_KEYS}, **SCENE_REFERENCE}
                references[key] = replay(variants[variant], ref, commands)["path"]
            r["max_deviation_um"] = 1e6 * float(np.abs(r.pop("path") - references[key]).max())
            rows[row] = r
        first = rows[next(iter(SCENE_ROWS))]
        for r in rows.values():
            r["time_ratio_to_defaults"] = r["median_ms"] / first["median_ms"]
        out[name] = {"load_average": os.getloadavg(), "rows": rows}
    return out


#: [plant] keys that make another plant (the reference keeps them; solver keys it sets).
PLANT_KEYS = ("law", "attach_offset", "mesh", "young_modulus", "poisson_ratio")


def model_and_circle(scene):
    """The model and the benchmark's circle (10 mm radius, 10 mm above rest, approached)."""
    model = softservo.Robot(scene)
    rest = model.effector_position()
    circle = Circle(0.010, 191, centre=rest + np.array([0.0, 0.0, 0.010]))
    return model, circle.approached_from(rest, 20)


def circle_commands(scene, steps):
    """The commands open-loop control sends along the circle."""
    model, trajectory = model_and_circle(scene)
    return open_loop_commands(model, trajectory, steps)


def closed_loop_commands(scene, steps):
    """The robot commands of the paper's closed loop on the default plant (ideal sensor)."""
    model, trajectory = model_and_circle(scene)
    loop = ServoLoop(make_simulated_robot(scene), make_controller("closed-loop", model), trajectory)
    return np.array([loop.step().delta_a for _ in range(steps)])


def run_plant(scene, plant_overrides, commands, repeats):
    """Per-step times (s), FEM stats and the effector path of one plant configuration."""
    overrides = {"plant": plant_overrides, "sensor": {"noise": 0.0}}
    robot = make_simulated_robot(scene, overrides=overrides)
    times, iterations, factorizations, path = [], [], [], None
    for _ in range(repeats):
        robot.reset()
        effector = []
        for cmd in commands:
            t0 = time.perf_counter()
            robot.send(cmd)
            times.append(time.perf_counter() - t0)
            stats = robot.plant.robot.stats
            iterations.append(stats.iterations)
            factorizations.append(stats.factorizations)
            effector.append(robot.truth().effector)
        path = np.array(effector)
    return {
        "tets": robot.plant.robot.n_elements,
        "median_ms": 1e3 * float(np.median(times)),
        "mean_ms": 1e3 * float(np.mean(times)),
        "steps_per_s": 1.0 / float(np.median(times)),
        "iterations": float(np.mean(iterations)),
        "factorizations": float(np.mean(factorizations)),
        "path": path,
    }


def bench_plant(scene, steps, repeats):
    """Rows by command stream and plant configuration; the open-loop commands."""
    streams = {"open loop": circle_commands(scene, steps)}
    console.print("[dim]recording the closed loop's commands[/dim]")
    streams["closed loop"] = closed_loop_commands(scene, steps)
    out = {}
    for stream, commands in streams.items():
        reference = run_plant(scene, REFERENCE, commands, 1)["path"]
        rows = {}
        for name, overrides in PLANT_ROWS.items():
            console.print(f"[dim]{stream}: {name}[/dim]")
            row = run_plant(scene, overrides, commands, repeats)
            path = row.pop("path")
            if "mesh" not in overrides:  # same mesh as the reference
                row["max_deviation_um"] = 1e6 * float(np.abs(path - reference).max())
            rows[name] = row
        default = rows[next(iter(PLANT_ROWS))]
        for row in rows.values():
            row["time_ratio_to_default"] = row["median_ms"] / default["median_ms"]
        out[stream] = rows
    return out, streams["open loop"]


def bench_sensors(scene, commands, frames):
    """Median cost of one sensor frame (ideal, camera) on the plant's true effector path."""
    robot = make_simulated_robot(scene, overrides={"plant": {"mesh": "diamond.vtu"}})
    path = []
    for cmd in commands:
        robot.send(cmd)
        path.append(robot.plant.effector_points.copy())
    path = (path * (frames // len(path) + 1))[:frames]
    out = {}
    for kind in ("ideal", "camera"):
        cam = make_simulated_robot(
            scene, sensor=kind, overrides={"plant": {"mesh": "diamond.vtu"}}, seed=1
        )
        sensor: Sensor = cam.sensor
        sensor.reset(path[0])
        times, errors = [], []
        for k, markers in enumerate(path[1:], start=1):
            t0 = time.perf_counter()
            sensor.capture(k, markers)
            reading = sensor.reading(k)
            times.append(time.perf_counter() - t0)
            if reading.valid:
                errors.append(np.linalg.norm(reading.position - markers.reshape(-1)))
        out[kind] = {
            "median_ms": 1e3 * float(np.median(times)),
            "frames_per_s": 1.0 / float(np.median(times)),
            "error_rms_mm": 1e3 * float(np.sqrt(np.mean(np.square(errors)))),
            "error_max_mm": 1e3 * float(np.max(errors)),
            "valid_fraction": len(errors) / len(times),
        }
        if kind == "camera":
            obs = sensor.observer
            render, track = [], []
            for k, markers in enumerate(path[:50]):
                t0 = time.perf_counter()
                images = obs.mocap.render(markers)
                t1 = time.perf_counter()
                obs.mocap.tracker.process(images, 1e3 + k * cam.dt)
                render.append(t1 - t0)
                track.append(time.perf_counter() - t1)
            out[kind]["render_ms"] = 1e3 * float(np.median(render))
            out[kind]["track_ms"] = 1e3 * float(np.median(track))
    out["camera"]["ratio_to_ideal"] = out["camera"]["median_ms"] / out["ideal"]["median_ms"]
    return out


def print_scenes(scenes, steps):
    wide = Console(width=170)
    t = Table(
        title=f"Simulated robot per scene (send: servos + FEM + sensor), {steps} steps, CPU time"
    )
    for col in ("scene", "plant", "law / policy", "settle s", "median ms", "mean ms", "Hz",
                "ratio", "Newton its", "factors", "max dev (µm)"):  # fmt: skip
        t.add_column(col, justify="left" if col in ("scene", "plant", "law / policy") else "right")
    for name, scene in scenes.items():
        for row, r in scene["rows"].items():
            t.add_row(
                name, row, f"{r['law']} / {r['policy']}",
                f"{r['settle_s']:.2f} ({r['settle_load_steps']})", f"{r['median_ms']:.1f}",
                f"{r['mean_ms']:.1f}", f"{r['steps_per_s']:.1f}",
                f"{r['time_ratio_to_defaults']:.2f}", f"{r['iterations']:.2f}",
                f"{r['factorizations']:.2f}", f"{r['max_deviation_um']:.2g}",
            )  # fmt: skip
        load = ", ".join(f"{v:.1f}" for v in scene["load_average"])
        t.add_row(name, f"[dim]load average after: {load}[/dim]")
        t.add_section()
    wide.print(t)
    wide.print(
        "settle: CPU s to build the robot (load steps: 1 = at once); the Trunk's former table: "
        "corotational, attachments 1 mm along +z, Newton; max dev: effector against Newton "
        "at rtol 1e-9 on the same plant"
    )


def print_tables(plant, sensors, steps, repeats):
    t = Table(title=f"Plant step (send: servos + FEM solve + sensor), {steps} steps x {repeats}")
    for col in ("commands", "plant", "tets", "median ms", "mean ms", "steps/s", "ratio",
                "Newton its", "factors", "max dev (µm)"):  # fmt: skip
        t.add_column(col, justify="left" if col in ("commands", "plant") else "right")
    for stream, rows in plant.items():
        for name, r in rows.items():
            dev = r.get("max_deviation_um")
            t.add_row(
                stream, name, str(r["tets"]), f"{r['median_ms']:.1f}", f"{r['mean_ms']:.1f}",
                f"{r['steps_per_s']:.1f}", f"{r['time_ratio_to_default']:.2f}",
                f"{r['iterations']:.2f}", f"{r['factorizations']:.2f}",
                "-" if dev is None else f"{dev:.2g}",
            )  # fmt: skip
        t.add_section()
    console.print(t)
    s = Table(title="Sensor, per frame (on the plant's effector path)")
    for col in ("sensor", "median ms", "frames/s", "ratio", "rms error (mm)", "max error (mm)"):
        s.add_column(col, justify="left" if col == "sensor" else "right")
    cam = sensors["camera"]
    ideal = sensors["ideal"]
    s.add_row(
        "ideal (σ = 0.1 mm)", f"{ideal['median_ms']:.3f}", f"{ideal['frames_per_s']:.0f}", "1",
        f"{ideal['error_rms_mm']:.3f}", f"{ideal['error_max_mm']:.3f}",
    )  # fmt: skip
    s.add_row(
        f"camera (render {cam['render_ms']:.1f} + track {cam['track_ms']:.1f} ms)",
        f"{cam['median_ms']:.2f}", f"{cam['frames_per_s']:.0f}", f"{cam['ratio_to_ideal']:.0f}",
        f"{cam['error_rms_mm']:.3f}", f"{cam['error_max_mm']:.3f}",
    )  # fmt: skip
    console.print(s)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="40 steps, one repeat")
    parser.add_argument("--steps", type=int, default=None, help="plant steps (default 120)")
    parser.add_argument("--repeats", type=int, default=None, help="passes (default 2)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--only", choices=("scenes", "diamond"), default=None,
        help="only the per-scene rows, or only the Diamond's fine-mesh and sensor rows",
    )  # fmt: skip
    parser.add_argument(
        "--scenes", default="trunk,finger,diamond", help="scenes of the per-scene rows"
    )
    args = parser.parse_args()
    steps = args.steps or (40 if args.quick else 120)
    repeats = args.repeats or (1 if args.quick else 2)
    if steps < 2 or repeats < 1:
        parser.error("--steps must be >= 2 and --repeats >= 1")
    result = {"steps": steps, "repeats": repeats, "load_average_start": os.getloadavg()}
    if args.only != "diamond":
        result["scenes"] = bench_scenes(args.scenes.split(","), steps)
    if args.only != "scenes":
        scene = softservo.find_scene("diamond")
        result["plant"], commands = bench_plant(scene, steps, repeats)
        result["sensor"] = bench_sensors(scene, commands, frames=max(steps, 100))
    if args.json:
        print(json.dumps(result))
        return
    console.print(f"load average at the start: {result['load_average_start']}")
    if "scenes" in result:
        print_scenes(result["scenes"], steps)
    if "plant" in result:
        print_tables(result["plant"], result["sensor"], steps, repeats)


if __name__ == "__main__":
    main()
