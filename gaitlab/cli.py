"""The ``gaitlab`` command.

The run commands (``gaitlab run KIND``; ``gaitlab stand`` and ``gaitlab experiment N`` are the
same for their kinds) come from the registry of run kinds (:mod:`gaitlab.experiments.registry`):
each option below sets one field of the kind's options type (:data:`RUN_OPTIONS`), and an
option the kind's type does not have is refused, naming the kinds that take it. Every option
given is recorded in the run's config.json (``options``).

Every command that makes a run prints the run directory as the last line of standard
output (``validate`` prints the path of the ``validation.json`` it wrote), and a short summary
on standard error (:func:`summary_lines`: status, steps and strides, the headline figures,
warnings, where the files are, how to open the recording). Usage errors, bad input and OS
errors while writing (a full disk, no permission) exit with status 2 and a one-line message
on standard error; a run that stopped for a physical reason (fell, diverged, tracking lost)
exits 1 after writing its run directory; an interrupted run exits 130 — SIGINT and SIGTERM
are handled from the start of :func:`main` (loading, planning, simulating, writing: the run
directory says in which stage). ``--overwrite`` replaces a run in ``--out`` that died or
finished (never one in progress).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from gaitlab.cli_options import BY_FLAG, RUN_OPTIONS, add_run_options, positive_float, positive_int

# One BLAS thread per process: the lab's matrices are mid-sized and its sweeps and output workers are
# processes of their own; on a 2-core machine OpenBLAS's threads made a 36000×80 product 20-70× slower
# (measured in the trunk solve). Set before NumPy loads; a user's own setting wins.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

EXIT_USAGE, EXIT_FAULT, EXIT_INTERRUPTED = 2, 1, 130

_COMMAND = __name__ == "__main__" or Path(sys.argv[0]).name == "gaitlab"  # the command (not an import by a test)
if _COMMAND:
    from gaitlab.experiments.interrupts import hold_signals_until_main  # SIGINT/SIGTERM handled from here on (held
    hold_signals_until_main()                                          # until main, which raises them where caught)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        unknown = _unknown_run_option(message)
        if unknown is not None:
            message = unknown
        sys.stderr.write(f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")
        sys.exit(EXIT_USAGE)


def _unknown_run_option(message: str) -> str | None:
    """argparse's "unrecognized arguments: --steps 5" for a run option another kind takes, as the registry's
    one line (which kinds take it)."""
    if not message.startswith("unrecognized arguments:") or not _RUN_KIND:
        return None
    flags = [w.split("=")[0] for w in message.split(":", 1)[1].split() if w.startswith("--")]
    known = [f for f in flags if f in BY_FLAG]
    if not known:
        return None
    from gaitlab.experiments.registry import refuse_option, run_kind
    return str(refuse_option(run_kind(_RUN_KIND[0]), BY_FLAG[known[0]].field, known[0]))


_RUN_KIND: list[str] = []  # the kind a run subcommand stands for (set while parsing, for _unknown_run_option)


def build_parser() -> argparse.ArgumentParser:
    from gaitlab.experiments.registry import run_kinds
    parser = _Parser(prog="gaitlab", description="A gait lab around the 14-dof Wilson biped "
                     "(PyBullet simulation, ZMP/CoP/foot-switch analysis, rerun recordings).")
    parser.add_argument("--version", action="version", version=f"gaitlab {_version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("urdf", help="regenerate urdf/wilson.urdf and urdf/wilson_rig.urdf from the body spec")
    p.add_argument("--preset", default="wilson", help="body preset (default: wilson)")
    p.add_argument("--out-dir", type=Path, default=None, help="folder for the URDFs (default: the repo's urdf/)")

    kinds = run_kinds()
    lines = "; ".join(f"{k.name}: {k.summary}" for k in kinds)
    p = sub.add_parser("run", help="run any kind of run by name (" + ", ".join(k.name for k in kinds) + ")",
                       description=f"Run one kind of run. Kinds — {lines}.")
    p.add_argument("kind", choices=[k.name for k in kinds], metavar="KIND", help="the run kind")
    add_run_options(p, None)

    stand = next(k for k in kinds if k.name == "stand")
    p = sub.add_parser("stand", help="standing check: the free biped standing still in quiet stance")
    add_run_options(p, set(stand.option_names))

    numbered = [k for k in kinds if k.name.startswith("experiment-")]
    p = sub.add_parser("experiment", help="run experiment " + ", ".join(
        f"{k.name.split('-', 1)[1]} ({k.summary})" for k in numbered))
    p.add_argument("number", type=int, choices=[int(k.name.split("-", 1)[1]) for k in numbered],
                   help="experiment number")
    add_run_options(p, set().union(*(k.option_names for k in numbered)))

    p = sub.add_parser("bench", help="benchmark the simulation loop against bare PyBullet")
    p.add_argument("--out", type=Path, default=None, metavar="FILE", help="JSON file (default runs/bench/<id>.json)")
    p.add_argument("--repeats", type=positive_int, default=3, help="repeats per measurement (median reported)")

    from gaitlab.tools.sweep import add_sweep_parser
    add_sweep_parser(sub)
    from gaitlab.tools.study_command import add_study_parser
    add_study_parser(sub)
    from gaitlab.validation.validate import add_validate_parser
    add_validate_parser(sub, positive_float)
    return parser


def _version() -> str:
    from gaitlab import __version__
    return __version__


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Warnings (a loader's interpolated gap, a zeroed constant column) as one line each, plain numbers."""
    from gaitlab.errors import plain_numbers
    sys.stderr.write(f"gaitlab: warning: {plain_numbers(' '.join(str(message).split()))}\n")


def _run_kind_of(argv: list[str]) -> str | None:
    """The run kind a command line asks for, read before parsing (for the refusal message)."""
    words = [w for w in argv if not w.startswith("-")]
    if not words:
        return None
    if words[0] == "stand":
        return "stand"
    if words[0] == "experiment" and len(words) > 1:
        return f"experiment-{words[1]}"
    if words[0] == "run" and len(words) > 1:
        return words[1]
    return None


def main(argv: list[str] | None = None) -> int:
    from gaitlab.experiments.interrupts import install_signal_handlers, restore_signal_handlers
    previous = install_signal_handlers()  # SIGINT and SIGTERM: KeyboardInterrupt from here on, whatever the stage
    code = None
    try:
        code = _main(argv)
        return code
    finally:
        if _COMMAND:  # the process ends with the status computed: a signal now cannot lose anything
            from gaitlab.experiments.interrupts import forget_unhandled_interrupt, ignore_signals
            ignore_signals()
            if code == EXIT_INTERRUPTED:  # caught: the process ends with 130, not by SIGINT (the function's doc)
                forget_unhandled_interrupt()
        else:
            restore_signal_handlers(previous)


def _main(argv: list[str] | None) -> int:
    from gaitlab.experiments.interrupts import raise_held_signal
    os.environ.setdefault("MPLBACKEND", "Agg")
    import warnings
    warnings.showwarning = _one_line_warning
    argv = list(sys.argv[1:] if argv is None else argv)
    kind = _run_kind_of([str(a) for a in argv])
    _RUN_KIND[:] = [kind] if kind else []
    from gaitlab.errors import GaitlabError
    try:
        raise_held_signal()  # a signal since the command's import
        try:
            args = build_parser().parse_args([str(a) for a in argv])
        except SystemExit as exc:  # --help, --version, or a usage error already written on one line
            return exc.code if isinstance(exc.code, int) else EXIT_USAGE
        return _dispatch(args)
    except GaitlabError as exc:
        sys.stderr.write(f"gaitlab: error: {exc}\n")
        return EXIT_USAGE
    except OSError as exc:  # outside a run (validate's files, a sweep's table): one line, the file and the cause
        from gaitlab.experiments.lifecycle import os_error_message
        sys.stderr.write(f"gaitlab: error: {os_error_message(exc)}\n")
        return EXIT_USAGE
    except KeyboardInterrupt as exc:
        from gaitlab.experiments.lifecycle import close_progress, signal_name
        close_progress()
        run_dir = getattr(exc, "run_dir", None)
        where = f": the run in {run_dir} is marked interrupted" if run_dir is not None else ""
        sys.stderr.write(f"gaitlab: interrupted ({signal_name(exc)}){where}\n")
        if run_dir is not None:
            print(run_dir)
        return EXIT_INTERRUPTED


def _finish(result) -> int:
    from gaitlab.experiments.lifecycle import close_progress
    close_progress()
    from gaitlab.errors import plain_numbers
    sys.stderr.write("".join(f"gaitlab: {plain_numbers(line)}\n" for line in summary_lines(result)))
    print(result.run_dir)
    return {"ok": 0, "interrupted": EXIT_INTERRUPTED}.get(result.status, EXIT_FAULT)


def _figure(value, spec: str) -> str:
    return f"{value:{spec}}" if isinstance(value, (int, float)) and value == value else "n/a"


def summary_lines(result) -> list[str]:
    """The end-of-run summary (without the ``gaitlab:`` prefix): status and length, the headline figures —
    stance, double support, peak vertical force, peak joint moments per kg — the quality warnings, where the
    files are and how to open the recording."""
    m, status = result.metrics, result.status
    sim, gait, quality = m.get("sim") or {}, m.get("gait") or {}, m.get("quality") or {}
    kind = m.get("experiment", "run")
    length = []
    if sim.get("steps") is not None:
        length.append(f"{sim['steps']:,} of {sim.get('steps_planned', sim['steps']):,} steps "
                      f"({sim['steps'] * sim.get('dt_s', 0.001):.1f} s simulated)")
    strides = [gait.get(side, {}).get("strides") for side in ("left", "right")]
    if any(strides):
        length.append(f"{' / '.join(str(n) for n in strides)} strides (left / right)")
    walk = m.get("walk") or {}
    if walk.get("steps_planned") is not None:
        length.append(f"{walk.get('steps_completed')} of {walk['steps_planned']} planned steps walked")
    lines = [f"{kind} {status}" + (": " + ", ".join(length) if length else "")]
    stopped = m.get("stopped") or {}
    if status != "ok":
        at = f" (stage {stopped['stage']})" if stopped.get("stage") else ""
        lines.append(f"run ended with status {status}{at}" + (f": {stopped['reason']}" if stopped.get("reason")
                                                               else ""))
    left, right = gait.get("left") or {}, gait.get("right") or {}
    if left.get("stance_pct") is not None or quality.get("peak_vertical_force_bw") is not None:
        lines.append(f"stance {_figure(left.get('stance_pct'), '.1f')} / {_figure(right.get('stance_pct'), '.1f')} % "
                     f"(left / right), double support {_figure(gait.get('double_support_pct'), '.1f')} %, peak "
                     f"vertical force {_figure(quality.get('peak_vertical_force_bw'), '.2f')} BW")
    torque, mass = m.get("torque") or {}, (m.get("model") or {}).get("mass_kg")
    if torque and mass:
        peaks = [f"{joint} {max(torque.get(f'{s}_{name}', 0.0) for s in 'lr') / mass:.2f}"
                 for joint, name in (("hip", "hip_pitch"), ("knee", "knee"), ("ankle", "ankle_pitch"))]
        lines.append(f"peak joint moments {', '.join(peaks)} N·m/kg (sagittal, per kg of the model)")
    lines += [f"warning: {w}" for w in quality.get("warnings", [])]
    root = Path(result.run_dir)
    if root.is_dir():
        names = sorted(p.name for p in root.iterdir() if not p.name.startswith("."))
        figures = [n for n in names if n.endswith(".png")]
        listed = [n for n in names if not n.endswith(".png")] + ([f"{len(figures)} figures"] if figures else [])
        lines.append(f"files in {root}: {', '.join(listed)}")
        if (root / "recording.rrd").is_file():
            lines.append(f"open the recording: rerun {root / 'recording.rrd'}")
    return lines


def run_options(kind, args) -> dict:
    """The options fields a parsed command line gives for ``kind`` (a :class:`RunKind`); an option the kind
    does not take is refused (InputError naming the kinds that take it)."""
    from gaitlab.errors import InputError
    from gaitlab.experiments.registry import refuse_option
    given = {}
    for option in RUN_OPTIONS:
        if option.field not in vars(args):
            continue
        if option.field not in kind.option_names:
            raise refuse_option(kind, option.field, option.flag)
        value = vars(args)[option.field]
        given[option.field] = option.convert(value) if option.convert is not None else value
    if ("height_m" in given or "mass_kg" in given) and given.get("preset_name") != "anthropometric":
        raise InputError("--height/--mass: they set the subject of --preset anthropometric; add that preset")
    if "preset_name" in given:  # the body is checked before anything runs
        from gaitlab.model import preset
        preset(given["preset_name"], given.get("height_m", 1.75), given.get("mass_kg", 75.0))
    return given


def _dispatch(args) -> int:
    if args.command == "urdf":
        from gaitlab.experiments import URDF_DIR
        from gaitlab.model import preset, write_urdf
        spec = preset(args.preset)
        folder = args.out_dir or URDF_DIR
        for rig, name in ((False, "wilson.urdf"), (True, "wilson_rig.urdf")):
            print(write_urdf(spec, folder / name, rig=rig))
        return 0
    if args.command in ("run", "stand", "experiment"):
        from gaitlab.experiments.registry import run, run_kind
        name = {"run": getattr(args, "kind", None), "stand": "stand"}.get(args.command) or f"experiment-{args.number}"
        kind = run_kind(name)
        return _finish(run(kind.name, out=args.out, overwrite=args.overwrite, **run_options(kind, args)))
    if args.command == "bench":
        from gaitlab.tools import bench
        path = bench.run_bench(out=args.out, repeats=args.repeats)
        print(path)
        return 0
    if args.command == "sweep":
        from gaitlab.tools.sweep import main_sweep
        return main_sweep(args)
    if args.command == "study":
        from gaitlab.tools.study_command import main_study
        return main_study(args)
    if args.command == "validate":
        from gaitlab.validation.validate import main_validate
        return main_validate(args)
    raise AssertionError(args.command)


if __name__ == "__main__":
    sys.exit(main())
