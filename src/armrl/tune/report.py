"""What a sweep leaves to look at: ``best.toml`` (or ``pareto/`` for several objectives), ready
for ``armrl train --config``, and ``report/``: Optuna's optimization history, parameter
importances and parallel-coordinate plot, and the top trials with each one's command.

The same study can be browsed live with optuna-dashboard on its storage:
``optuna-dashboard sqlite:///DIR/study.db`` (``pip install optuna-dashboard``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from armrl.tune.space import Space

TOP = 10  #: trials in the report's table


def _finished(study):
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))


def _config_text(config: str, trial, study, note: str) -> str:
    from armrl.config import load_any, to_toml
    from armrl.tune.space import override

    sets = [
        *study.user_attrs.get("overrides", []),
        *(override(k, v) for k, v in _decoded(trial.params).items()),
    ]
    values = trial.values if len(trial.values) > 1 else trial.value
    header = (
        f"# {note}: trial {trial.number} of study {study.study_name!r}, objective {values}.\n"
        f"# Its run: {trial.user_attrs.get('folder')}; its command:\n"
        f"# {trial.user_attrs.get('command')}\n"
    )
    return header + to_toml(load_any(config, sets))


def _decoded(params: dict[str, Any]) -> dict[str, Any]:
    import json

    return {
        k: json.loads(v) if isinstance(v, str) and v[:1] in "[{" else v for k, v in params.items()
    }


def write_best(study, space: Space, config: str, out: Path) -> dict[str, Path]:
    """The best configuration as a TOML for ``armrl train --config`` (``best.toml``), or every
    Pareto-optimal one under ``pareto/`` where the study has several objectives."""
    from armrl.runs import atomic_write_text

    if not _finished(study):
        return {}
    if not space.multi_objective:
        best = study.best_trial
        return {
            "best": atomic_write_text(
                out / "best.toml", _config_text(config, best, study, "The best")
            )
        }
    files = {}
    for trial in study.best_trials:
        path = out / "pareto" / f"trial{trial.number:04d}.toml"
        files[f"pareto-{trial.number}"] = atomic_write_text(
            path, _config_text(config, trial, study, "Pareto-optimal")
        )
    return files


def _plot(kind: str, study, path: Path, target_name: str, space: Space) -> str:
    """One of Optuna's matplotlib plots as PNG; returns a Markdown image or why it is absent."""
    import matplotlib

    matplotlib.use("Agg")
    from optuna.visualization import matplotlib as ov

    from armrl.runs import save_figure

    kwargs: dict[str, Any] = {"target_name": target_name}
    if space.multi_objective:
        kwargs["target"] = lambda t: t.values[0]
    try:
        ax = {
            "history": ov.plot_optimization_history,
            "importances": ov.plot_param_importances,
            "parallel": ov.plot_parallel_coordinate,
        }[kind](study, **kwargs)
    except (ValueError, RuntimeError, ZeroDivisionError) as exc:
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        return f"({kind}: not drawn, {why})"
    figure = ax.figure if hasattr(ax, "figure") else ax.flat[0].figure
    figure.set_size_inches(8, 4.5)
    figure.tight_layout()
    save_figure(figure, path)
    return f"![{kind}]({path.name})"


def write_report(study, space: Space, out: Path, url: str) -> Path:
    """``out/report/README.md`` with the three plots and the top trials."""
    from optuna.trial import TrialState

    from armrl.runs import atomic_write_text

    folder = out / "report"
    folder.mkdir(parents=True, exist_ok=True)
    target = space.metrics[0]
    trials = study.get_trials(deepcopy=False)
    objectives = [f"{m} ({d})" for m, d in zip(space.metrics, space.directions, strict=True)]
    counts = {s.name.lower(): sum(t.state == s for t in trials) for s in TrialState}
    lines = [
        f"# Sweep {study.study_name!r}",
        "",
        f"Objective: {', '.join(objectives)}.",
        "Trials: " + ", ".join(f"{n} {s}" for s, n in counts.items() if n) + ".",
        "",
    ]
    for kind in ("history", "importances", "parallel"):
        lines += [_plot(kind, study, folder / f"{kind}.png", target, space), ""]
    done = _finished(study)
    reverse = space.directions[0] == "maximize"
    done = sorted(done, key=lambda t: t.values[0], reverse=reverse)[:TOP]
    lines += [
        f"## Top trials (by {target})",
        "",
        "| trial | " + " | ".join(space.metrics) + " | parameters | command |",
        "|---|" + "---|" * len(space.metrics) + "---|---|",
    ]
    for t in done:
        params = ", ".join(f"{k} = {v}" for k, v in _decoded(t.params).items())
        values = " | ".join(f"{v:g}" for v in t.values)
        lines.append(f"| {t.number} | {values} | {params} | `{t.user_attrs.get('command')}` |")
    lines += ["", f"Browse the study live: `optuna-dashboard {url}`"]
    return atomic_write_text(folder / "README.md", "\n".join(lines).rstrip() + "\n")
