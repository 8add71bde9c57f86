"""The embedded broker's puts are atomic: a consumer never takes a half-written message."""

from __future__ import annotations

import os

from services.settings import Settings
from services.worker.config import make_celery
from services.worker.dispatch import Dispatcher


def test_a_message_appears_whole_or_not_at_all(tmp_path, monkeypatch):
    settings = Settings(data_dir=tmp_path, database_url=f"sqlite:///{tmp_path}/t.db")
    celery = make_celery(settings)
    queue = settings.broker_folder / "queue"
    seen_before_rename = []
    replace = os.replace

    def spy(src, dst):
        # The moment before the message becomes visible: complete aside, absent in place.
        seen_before_rename.append((os.path.getsize(src) > 0, os.path.exists(dst),
                                   Dispatcher(celery).queue_size()))  # fmt: skip
        replace(src, dst)

    monkeypatch.setattr(os, "replace", spy)
    assert Dispatcher(celery).rollouts([41, 42])
    assert seen_before_rename == [(True, False, 0), (True, False, 1)]
    assert sorted(p.suffix for p in queue.iterdir()) == [".msg", ".msg"]
    with celery.connection_for_read() as connection:
        assert type(connection.default_channel).__module__ == "services.worker.fs_transport"
        channel = connection.default_channel
        bodies = [channel._get(settings.queue) for _ in range(2)]
    assert [b["headers"]["argsrepr"] for b in bodies] == ["[41]", "[42]"]
