"""The studio application: wires session, views, panels, loaders and the real-time loop together."""

from __future__ import annotations

import dataclasses
import logging
import threading
from dataclasses import dataclass
from pathlib import Path

import torch
import viser

from anybody_studio.editor.authoring import AuthoringSession
from anybody_studio.policy.bundle import BundleError, make_untrained_bundle
from anybody_studio.policy.controller import KeypointController
from anybody_studio.robot.meshes import find_mesh_dir, has_all_meshes
from anybody_studio.robot.model import build_model
from anybody_studio.server.api import ApiConfig, ApiConfigError, ApiServer
from anybody_studio.server.authoring_files import AUTOSAVE_NAME, AuthoringFiles
from anybody_studio.server.authoring_runner import AuthoringRunner
from anybody_studio.server.bundle_catalog import BundleCatalog, CheckpointWatcher, default_bundle, default_bundle_dir
from anybody_studio.server.commands import CommandQueue
from anybody_studio.server.job_monitor import JobMonitor
from anybody_studio.server.jobs import JobManager
from anybody_studio.server.loop import LoopStats, RealTimeLoop
from anybody_studio.server.motion_library import MotionLibrary
from anybody_studio.server.motion_loader import MotionLoader
from anybody_studio.server.panels.authoring_files_panel import AuthoringFilesPanel
from anybody_studio.server.panels.authoring_panel import AuthoringPanel
from anybody_studio.server.panels.base import Notifier
from anybody_studio.server.panels.jobs_panel import JobsPanel
from anybody_studio.server.panels.keypoint_panel import KeypointPanel
from anybody_studio.server.panels.live_panel import LivePanel
from anybody_studio.server.panels.policy_panel import PolicyPanel
from anybody_studio.server.panels.replay_panel import ReplayPanel
from anybody_studio.server.policy_loader import PolicyLoader
from anybody_studio.server.session import LiveSession, SessionConfig
from anybody_studio.server.studio_api import start_studio_api
from anybody_studio.server.view.authoring_view import AuthoringView
from anybody_studio.server.view.ghost_view import GhostView
from anybody_studio.server.view.keypoint_view import KeypointView
from anybody_studio.server.view.robot_view import RobotView

log = logging.getLogger("anybody_studio.studio")
PANEL_SYNC_PERIOD_S = 0.2


class StudioError(Exception):
    """The studio cannot start (bad checkpoint, mesh folder, port...); the message says why."""


@dataclass(frozen=True)
class StudioConfig:
    """Options of ``anybody-studio``."""

    checkpoint: Path | None = None
    """Policy bundle to run. Default: the shipped bundle in anybody_studio/policy/default/, else an untrained one."""
    motions: Path | None = None
    """Motions folder for replay and uploads. Default: ./motions when it exists."""
    host: str = "127.0.0.1"
    """Interface to bind; anything but 127.0.0.1/localhost exposes the studio to the network."""
    port: int = 8080
    """HTTP/WebSocket port (0: any free port). If it is taken, the next free one is used and printed."""
    runs: tuple[Path, ...] = (Path("runs"),)
    """Folders searched (recursively) for bundles to pick and watched for new checkpoints."""
    auto_swap: bool = False
    """Hot-swap new checkpoints as soon as the watcher finds them (otherwise they are offered)."""
    auto_reset: bool = True
    """Reset the robot automatically after a fall."""
    meshes: Path | None = None
    """Folder with the G1's visual meshes (default: looked up, see anybody-g1-meshes); primitives when absent."""
    max_upload_mb: float = 20.0
    """Largest motion upload accepted (MB)."""
    render_hz: float = 30.0
    """Frames per second streamed to the browsers."""
    shadows: bool = True
    """Cast shadows from the default lights (turn off for software-rendered browsers: a large speed-up)."""
    watch_period: float = 2.0
    """Seconds between two scans of the run folders."""
    torch_threads: int = 1
    """Threads torch may use for the policy (1 keeps the tick cost steady next to the physics)."""
    seed: int = 0
    """Seed of random choices (the bernoulli mask mode)."""
    keypoints: Path | None = None
    """Folder of authored keypoint trajectories (Author tab, /api/keypoints). Default: MOTIONS/keypoints, else
    ./keypoints."""
    api: bool = True
    """Serve the REST/WebSocket API (--no-api: do not)."""
    api_host: str = "127.0.0.1"
    """Interface of the API; anything but loopback needs --allow-remote and --api-token."""
    api_port: int = 8000
    """Port of the API (0: any free port). If it is taken, a free one is used and printed."""
    allow_remote: bool = False
    """Allow binding the API beyond loopback (requires --api-token)."""
    api_token: str | None = None
    """Token every API request must carry (Authorization: Bearer ...); at least 16 characters."""


def _initial_controller(checkpoint: Path | None) -> tuple[KeypointController, str, str]:
    """``(controller, label, warning)``; raises StudioError for an explicit checkpoint that cannot be used."""
    if checkpoint is not None:
        try:
            controller = KeypointController.from_bundle(checkpoint)
        except (BundleError, OSError) as e:
            raise StudioError(f"cannot use checkpoint {checkpoint}: {e}") from None
        if controller.policy is None:
            raise StudioError(f"{checkpoint} (stage {controller.bundle.stage}) has no KP5 encoder to run")
        return controller, Path(checkpoint).name, ""
    shipped = default_bundle()
    if shipped is not None:
        try:
            return KeypointController.from_bundle(shipped), f"default/{shipped.name}", ""
        except BundleError as e:
            log.warning("the shipped bundle %s cannot be used: %s", shipped, e)
    warning = "no trained policy found; running an UNTRAINED policy (random weights). Pass --checkpoint BUNDLE."
    return KeypointController.from_bundle(make_untrained_bundle("cpu")), "untrained (cpu preset)", warning


def _check_config(c: StudioConfig) -> None:
    problems = []
    if not 0 <= c.port <= 65535:
        problems.append(f"--port must be 0..65535, got {c.port}")
    if not 0 < c.render_hz <= 240:
        problems.append(f"--render-hz must be in (0, 240], got {c.render_hz}")
    if not c.max_upload_mb > 0:
        problems.append(f"--max-upload-mb must be positive, got {c.max_upload_mb}")
    if not 0 <= c.api_port <= 65535:
        problems.append(f"--api-port must be 0..65535, got {c.api_port}")
    if not c.watch_period > 0:
        problems.append(f"--watch-period must be positive, got {c.watch_period}")
    if c.checkpoint is not None and not Path(c.checkpoint).is_file():
        problems.append(f"--checkpoint {c.checkpoint} is not a file")
    if problems:
        raise StudioError("; ".join(problems))


class StudioApp:
    """One studio: a viser server around one live G1. Call :meth:`run` (blocks) or :meth:`start` (thread)."""

    def __init__(self, config: StudioConfig):
        _check_config(config)
        self.config = config
        torch.set_num_threads(max(1, config.torch_threads))
        mesh_dir = config.meshes if config.meshes is not None else find_mesh_dir()
        if config.meshes is not None and not has_all_meshes(Path(config.meshes)):
            raise StudioError(f"{config.meshes} does not hold every G1 mesh file")
        self.has_meshes = mesh_dir is not None
        self.mesh_dir = mesh_dir
        controller, label, self.warning = _initial_controller(config.checkpoint)
        motions = (
            config.motions if config.motions is not None else (Path("motions") if Path("motions").is_dir() else None)
        )
        if motions is not None and not Path(motions).is_dir():
            raise StudioError(f"motions folder {motions} does not exist")
        self.model = build_model(mesh_dir=mesh_dir)
        self.queue = CommandQueue()
        self.session = LiveSession(
            self.model, controller, label, SessionConfig(auto_reset=config.auto_reset, seed=config.seed)
        )
        try:
            self.server = viser.ViserServer(host=config.host, port=config.port, label="AnyBody Studio", verbose=False)
        except OSError as e:
            raise StudioError(f"cannot serve on {config.host}:{config.port}: {e}") from None
        self.server.scene.configure_default_lights(True, cast_shadow=config.shadows)
        self.server.initial_camera.position = (2.3, -2.1, 0.55)
        self.server.initial_camera.look_at = (0.0, 0.0, -0.15)
        self.robot_view = RobotView(self.server, self.model, self.has_meshes)
        self.ghost = GhostView(self.server, self.model, self.has_meshes)
        self.keypoints = KeypointView(self.server, self.queue)

        self.library = MotionLibrary(motions, max_upload_bytes=int(config.max_upload_mb * 1e6))
        self.motion_loader = MotionLoader(self.library, self.queue)
        self.motion_loader.register(self.session)
        self.policy_loader = PolicyLoader(self.queue, auto_swap=config.auto_swap)
        self.policy_loader.register(self.session)
        folders = [*config.runs, default_bundle_dir()]
        self.catalog = BundleCatalog(folders)
        self.watcher = CheckpointWatcher(self.catalog, self.policy_loader.on_new_checkpoint, config.watch_period)
        self.watcher.poll()  # fill the picker now; only later changes count as new checkpoints

        self._setup_authoring(motions)
        self.jobs = JobManager(config.runs[0])
        self.job_monitor = JobMonitor(self.jobs, self.queue)
        self.job_monitor.register(self.session)

        tabs = self.server.gui.add_tab_group()
        with tabs.add_tab("Live"):
            live = LivePanel(self.server, self.queue, self.warning)
        with tabs.add_tab("Keypoints"):
            kp = KeypointPanel(self.server, self.queue)
        with tabs.add_tab("Replay"):
            replay = ReplayPanel(self.server, self.queue, self.library, config.max_upload_mb)
        with tabs.add_tab("Author"):
            author = AuthoringPanel(self.server, self.queue, self.authoring)
            author_files = AuthoringFilesPanel(self.server, self.queue, self.authoring_files)
        with tabs.add_tab("Jobs"):
            jobs = JobsPanel(self.server, self.queue, self.job_monitor, self.library)
        with tabs.add_tab("Policy"):
            policy = PolicyPanel(self.server, self.queue, self.watcher, self.policy_loader, [str(f) for f in folders])
        self.panels = [live, kp, replay, author, author_files, jobs, policy]
        self.notify = Notifier(self.server)
        self._panel_sync_at = 0.0
        self._broken_panels: set[type] = set()
        if self.warning:
            log.warning(self.warning)

        @self.server.on_client_connect
        def _(client: viser.ClientHandle) -> None:
            if self.warning:
                client.add_notification("Untrained policy", self.warning, color="yellow", auto_close_seconds=15.0)

        self.loop = RealTimeLoop(self.session, self.queue, render=self.render, render_hz=config.render_hz)
        self._thread: threading.Thread | None = None
        self.api = self._start_api() if config.api else None

    def _setup_authoring(self, motions: Path | None) -> None:
        """The keyframe editor: its session (autosaved, recovered at start), runner, files and 3-D view."""
        c = self.config
        default = Path(motions) / "keypoints" if motions is not None else Path("keypoints")
        self.keypoints_dir = Path(c.keypoints if c.keypoints is not None else default).resolve()
        auth = AuthoringSession(autosave_path=self.keypoints_dir / AUTOSAVE_NAME, model=self.model)
        if auth.recover():
            log.info("recovered the autosaved authored trajectory from %s", auth.autosaver.path)
        self.authoring = AuthoringRunner(self.session, auth)
        self.authoring_files = AuthoringFiles(
            self.session, self.queue, auth, self.keypoints_dir, motions, self._send_download
        )
        self.authoring_view = AuthoringView(self.server)

    def _send_download(self, client_id: int, file_name: str, content: bytes) -> None:
        client = self.server.get_clients().get(client_id)
        if client is None:
            raise OSError(f"the browser that asked for {file_name} has gone")
        client.send_file_download(file_name, content, save_immediately=True)

    def _start_api(self) -> ApiServer:
        c = self.config
        api = ApiConfig(
            host=c.api_host,
            port=c.api_port,
            allow_remote=c.allow_remote,
            token=c.api_token,
            max_upload_mb=c.max_upload_mb,
        )
        try:
            api.check()
        except ApiConfigError as e:
            self.close_early()
            raise StudioError(str(e)) from None
        try:
            return start_studio_api(self, api)
        except ApiConfigError as e:
            if c.api_port == 0:
                self.close_early()
                raise StudioError(str(e)) from None
            log.info("API port %d is taken; using a free one", c.api_port)
            return start_studio_api(self, dataclasses.replace(api, port=0))

    @property
    def url(self) -> str:
        return f"http://{self.config.host}:{self.server.get_port()}"

    @property
    def api_url(self) -> str | None:
        return None if self.api is None else self.api.url

    # ---------------------------------------------------------------------------------------- frame
    def render(self, stats: LoopStats) -> None:
        """Push one frame (main loop thread): robot, ghost, keypoints, then panels and notices."""
        s = self.session
        self.authoring.frame()
        while s.notices:
            n = s.notices.popleft()
            if self.notify(n.title, n.body, n.level):  # repeats within a few seconds are neither shown nor logged
                log.info("%s: %s", n.title, n.body)
        if not self.server.get_clients():
            return  # nobody watching; a client that connects gets the scene as last sent, then live frames
        self.robot_view.set_follow(s.follow)
        with self.server.atomic():
            self.robot_view.update(s.data)
            ghost = s.replay.ghost_pose() if s.replay is not None else self.authoring.ghost_pose()
            if ghost is not None:
                self.ghost.show(*ghost)
            else:
                self.ghost.hide()
            self.keypoints.update(s)
            self.authoring_view.update(self.authoring.editor, visible=s.replay is None)
        now = self.loop.clock()
        if now - self._panel_sync_at >= PANEL_SYNC_PERIOD_S:
            self._panel_sync_at = now
            for panel in self.panels:
                try:
                    panel.sync(s, stats)
                except Exception:  # a panel bug must not stop the robot; log it once per panel
                    if type(panel) not in self._broken_panels:
                        self._broken_panels.add(type(panel))
                        log.exception("%s failed to refresh", type(panel).__name__)

    # ------------------------------------------------------------------------------------- lifetime
    def run(self) -> None:
        """Serve until :meth:`stop` (or Ctrl+C in the CLI)."""
        self.watcher.start()
        self.job_monitor.start()
        try:
            self.loop.run()
        finally:
            self.close()

    def start(self) -> None:
        """Run the loop on a background thread (tests, notebooks)."""
        self._thread = threading.Thread(target=self.run, name="studio-loop", daemon=True)
        self._thread.start()

    def request_stop(self) -> None:
        """Stop serving soon; safe in a signal handler (see RealTimeLoop.request_stop)."""
        self.loop.request_stop()

    def stop(self) -> None:
        """Stop serving and wait for the background loop of :meth:`start`."""
        self.request_stop()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def close_early(self) -> None:
        """Release what __init__ started when it fails after the viser server is up."""
        self.job_monitor.stop()
        self.authoring_files.close()
        self.authoring.auth.close()
        self.server.stop()

    def close(self) -> None:
        if self.api is not None:
            self.api.stop()
        self.job_monitor.stop()
        self.authoring_files.close()
        self.authoring.auth.close()
        self.watcher.stop()
        self.motion_loader.close()
        self.policy_loader.close()
        self.library.close()
        self.session.backend.close()
        self.server.stop()
