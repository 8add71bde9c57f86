"""The dashboard: a viser server, one `Session` per browser tab, one poller for all.

The poller reads the picker entries once per tick and hands them to every tab; each tab
reloads what it shows when that changed. The database is only ever read.
"""

from __future__ import annotations

import logging
import threading

import viser
from sqlalchemy.exc import SQLAlchemyError

from services.dashboard.poller import Poller
from services.dashboard.reader import Reader
from services.dashboard.replays import FrameStore
from services.dashboard.robot import load_urdf
from services.dashboard.session import Session
from services.dashboard.study_scene import bench_pose

log = logging.getLogger(__name__)

POLL_S = 1.0


class Dashboard:
    def __init__(self, url: str, host: str = "127.0.0.1", port: int = 8080,
                 poll_s: float = POLL_S):  # fmt: skip
        load_urdf()  # meshes ready before the first tab asks for a robot
        # The bench's pose needs core's seat settle (~2.5 s): done before a tab opens a
        # sit-to-stand study, not inside its first frame.
        threading.Thread(target=bench_pose, name="bench-pose", daemon=True).start()
        self.reader = Reader(url)
        self.frames = FrameStore(self.reader)
        self.server = viser.ViserServer(host=host, port=port, label="tcopt dashboard",
                                        verbose=False)  # fmt: skip
        self._configure(self.server)
        self.sessions: dict[int, Session] = {}
        self._lock = threading.Lock()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)
        self.poller = Poller(self.tick, poll_s)

    @staticmethod
    def _configure(server: viser.ViserServer) -> None:
        # No share button: viser's share link would publish the dashboard on the internet.
        server.gui.configure_theme(control_width="large", show_share_button=False)
        scene = server.scene
        # Software WebGL (no GPU) spends half a minute prefiltering an environment map.
        scene.configure_environment_map(hdri=None)
        scene.configure_default_lights(cast_shadow=False)
        scene.add_light_hemisphere("/lights/sky", intensity=1.2)
        scene.add_grid("/floor", 3.0, 3.0, cell_size=0.1, section_size=0.5)

    @property
    def port(self) -> int:
        return self.server.get_port()

    def _connect(self, client: viser.ClientHandle) -> None:
        session = Session(client, self.reader, self.frames)
        with self._lock:
            self.sessions[client.client_id] = session

    def _disconnect(self, client: viser.ClientHandle) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session.close()

    def tick(self) -> None:
        with self._lock:
            sessions = list(self.sessions.values())
        if not sessions:
            return
        try:
            entries = self.reader.entries()
        except SQLAlchemyError as exc:
            for session in sessions:
                session.report(str(exc.__cause__ or exc).splitlines()[0])
            return
        for session in sessions:
            session.refresh(entries)

    def start(self) -> None:
        self.poller.start()

    def stop(self) -> None:
        self.poller.stop()
        with self._lock:
            sessions, self.sessions = list(self.sessions.values()), {}
        for session in sessions:
            session.close()
        self.server.stop()
        self.reader.close()
