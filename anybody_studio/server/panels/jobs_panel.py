"""Jobs: start training stages with a preset and motions; list jobs with progress, curves, stop/resume, hot-swap."""

from __future__ import annotations

import math

import numpy as np
import viser
import viser.uplot as uplot

from anybody_studio.motion.errors import MotionError
from anybody_studio.server import commands as C
from anybody_studio.server.job_spec import PARENT_OPTION, PRESETS, STAGES, TASKS, JobSpec
from anybody_studio.server.panels.base import Panel

SHIPPED = "(shipped corpus)"
WHOLE_FOLDER = "(whole motions folder)"
NO_PARENT = "(none)"
NO_JOBS = "(no jobs yet)"
REWARD_TAG = "train/reward"
MAX_LOSSES = 3


def _duration(s: float | None) -> str:
    if s is None or not math.isfinite(s):
        return "-"
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


def aligned(curves: dict[str, list], tags: list[str]) -> tuple[np.ndarray, ...]:
    """x (steps, union) and one y array per tag on it (NaN where a tag has no value)."""
    steps = sorted({int(s) for t in tags for s, _ in curves.get(t, ())})
    x = np.array(steps, dtype=float)
    index = {s: i for i, s in enumerate(steps)}
    ys = []
    for t in tags:
        y = np.full(len(steps), np.nan)
        for s, v in curves.get(t, ()):
            y[index[int(s)]] = v
        ys.append(y)
    return (x, *ys)


class JobsPanel(Panel):
    def __init__(self, server: viser.ViserServer, queue: C.CommandQueue, monitor, library):
        super().__init__(server, queue)
        self.monitor = monitor
        self.library = library
        gui = server.gui
        with gui.add_folder("Start a job"):
            self.stage = gui.add_dropdown("Stage", STAGES, initial_value=STAGES[0])
            self.preset = gui.add_dropdown("Preset", PRESETS, initial_value="tiny")
            self.motions = gui.add_dropdown("Motions", (SHIPPED, WHOLE_FOLDER), initial_value=SHIPPED)
            self.parent = gui.add_dropdown("Input bundle", (NO_PARENT,), initial_value=NO_PARENT)
            self.task = gui.add_dropdown("Task (stage3)", TASKS, initial_value=TASKS[0])
            self.iterations = gui.add_number("Iterations (0: preset)", initial_value=0, step=1, min=0)
            self.name = gui.add_text("Run name (optional)", initial_value="")
            self.start = gui.add_button("Start job", icon=viser.Icon.PLAYER_PLAY, color="green")
            self.on_click(self.start, self._start_command)
        with gui.add_folder("Jobs"):
            self.job = gui.add_dropdown("Job", (NO_JOBS,), initial_value=NO_JOBS)
            self.job.on_update(lambda e: setattr(self.monitor, "selected", self._labels.get(e.target.value)))
            self.progress = gui.add_progress_bar(0.0, animated=False)
            self.details = gui.add_markdown("_No job selected._")
            self.stop = gui.add_button("Stop job", icon=viser.Icon.PLAYER_STOP, color="red")
            self.on_click(self.stop, lambda: self._job_command(C.StopJob))
            self.resume = gui.add_button("Resume job", icon=viser.Icon.PLAYER_PLAY)
            self.on_click(self.resume, lambda: self._job_command(C.ResumeJob))
            self.swap = gui.add_button("Swap in its final policy", icon=viser.Icon.REPLACE, color="green")
            self.on_click(self.swap, lambda: self._job_command(C.SwapJobBundle))
            self.plots = gui.add_folder("Curves")
        self.plot = None
        self._plot_tags: list[str] = []
        self._labels: dict[str, str] = {}
        self._parents: dict[str, str] = {}
        self._motion_names: tuple[str, ...] = ()
        self._curve_version = None

    # ------------------------------------------------------------------------------------- commands
    def _start_command(self) -> C.Command:
        choice = self.motions.value
        if choice == SHIPPED:
            motions = ()
        elif choice == WHOLE_FOLDER:
            motions = (str(self.library.folder),) if self.library.folder is not None else ()
        else:
            try:
                motions = (str(self.library.resolve(choice)),)
            except MotionError as e:
                return C.Notify("Cannot start the job", str(e), "error")
        stage = self.stage.value
        parent = self._parents.get(self.parent.value) if stage in PARENT_OPTION else None
        iterations = int(self.iterations.value) or None
        task = self.task.value if stage == "stage3" else ""
        spec = JobSpec(stage, self.preset.value, motions, self.name.value.strip(), iterations, parent=parent, task=task)
        return C.StartJob(spec)

    def _job_command(self, kind) -> C.Command | None:
        job_id = self._labels.get(self.job.value)
        return None if job_id is None else kind(job_id)

    # ------------------------------------------------------------------------------------------ sync
    def sync(self, session, stats) -> None:
        jobs = self.monitor.jobs
        labels = {f"{j.id} ({j.state})": j.id for j in jobs}
        if labels != self._labels:
            current = self._labels.get(self.job.value)
            self._labels = labels
            self.job.options = tuple(labels) or (NO_JOBS,)
            wanted = self.monitor.selected or current or (jobs[0].id if jobs else None)
            label = next((k for k, v in labels.items() if v == wanted), None)
            if label is not None:
                self.job.value = label
                self.monitor.selected = wanted
        parents = {f"{j.id}/final.pt": j.final_bundle for j in jobs if j.final_bundle}
        if parents != self._parents:
            self._parents = parents
            self.parent.options = (NO_PARENT, *parents)
        self.parent.disabled = self.stage.value not in PARENT_OPTION
        self.task.disabled = self.stage.value != "stage3"
        self.iterations.disabled = self.stage.value == "pipeline"
        names = (SHIPPED, WHOLE_FOLDER, *self.library.names()[:200])
        if names != self._motion_names:
            self._motion_names = names
            self.motions.options = names
        info = self.monitor.get(self._labels.get(self.job.value))
        self._show(info)

    def _show(self, info) -> None:
        self.stop.disabled = info is None or not info.can_stop
        self.resume.disabled = info is None or not info.can_resume
        self.swap.disabled = info is None or info.final_bundle is None
        if info is None:
            self.progress.value = 0.0
            self.details.content = "_No job selected._"
            return
        self.progress.value = round(100.0 * info.progress, 1)
        self.progress.color = {"failed": "red", "finished": "green", "stopped": "gray"}.get(info.state, "blue")
        rate = f"{info.steps_per_s:.0f} steps/s" if info.steps_per_s else "- steps/s"
        lines = [
            f"**{info.id}**: {info.stage}, preset `{info.preset}`, **{info.state}**",
            f"iteration {info.iteration} / {info.total or '?'}, {rate}, ETA {_duration(info.eta_s)}",
        ]
        for k in ("reward", "episode_length"):
            if k in info.metrics:
                lines.append(f"{k}: {info.metrics[k]:.4g}")
        if info.final_bundle:
            lines.append(f"final bundle: `{info.final_bundle}`")
        if info.error:
            lines.append(f"**error:** {info.error}")
        text = "  \n".join(lines)
        if info.log_tail:
            text += "\n\n```\n" + "\n".join(info.log_tail.splitlines()[-15:]) + "\n```"
        self.details.content = text
        self._show_curves(info.id)

    def _show_curves(self, job_id: str) -> None:
        owner, curves = self.monitor.curves
        if owner != job_id or not curves:
            return
        key = (job_id, tuple((t, len(v), v[-1][0] if v else None) for t, v in sorted(curves.items())))
        if key == self._curve_version:
            return
        self._curve_version = key
        losses = sorted(t for t in curves if t.startswith("loss/"))[:MAX_LOSSES]
        tags = [t for t in (REWARD_TAG, *losses) if t in curves]
        if not tags:
            return
        data = aligned(curves, tags)
        if len(data[0]) < 2:
            data = tuple(np.concatenate([a, a]) if len(a) else np.zeros(2) for a in data)
        if tags != self._plot_tags or self.plot is None:
            self._plot_tags = tags
            if self.plot is not None:
                self.plot.remove()
            with self.plots:
                self.plot = self.server.gui.add_uplot(
                    data,
                    (uplot.Series(label="iteration"), *(self._series(t, i) for i, t in enumerate(tags))),
                    title="Training curves",
                    scales={
                        "x": uplot.Scale(time=False, auto=True),
                        "r": uplot.Scale(auto=True),
                        "l": uplot.Scale(auto=True),
                    },
                    axes=(uplot.Axis(), uplot.Axis(scale="r", label="reward"), uplot.Axis(scale="l", side=1)),
                    aspect=1.6,
                )
        else:
            self.plot.data = data

    @staticmethod
    def _series(tag: str, i: int) -> uplot.Series:
        colors = ("green", "red", "blue", "orange")
        return uplot.Series(label=tag, stroke=colors[i % 4], width=2, scale="r" if tag == REWARD_TAG else "l")
