"""Kombu's filesystem transport with atomic puts: the embedded deployment's broker.

Kombu's `_put` creates the message file in the queue folder, then writes it; a consumer that
lists the folder in between moves the empty file away, reads "" and dies of a JSONDecodeError
(seen: a worker gone mid-study, so the study never finished). Here the message is written
under a name no consumer matches (`.part`) and renamed into place, which is atomic within one
file system: a consumer sees a message whole or not at all.

Consumers take the folder's files in name order. Kombu names them by the millisecond, as an
unpadded number: two messages of one millisecond came out in random order, and 999 sorted
after 1000. Names here start with the monotonic clock in nanoseconds, zero-padded, so the
queue is first in, first out across the machine's processes (one clock for all of them).
"""

from __future__ import annotations

import os
import uuid
from time import monotonic_ns

from kombu.exceptions import ChannelError
from kombu.transport import filesystem
from kombu.utils.encoding import str_to_bytes
from kombu.utils.json import dumps


class Channel(filesystem.Channel):
    def _put(self, queue, payload, **kwargs):
        name = f"{monotonic_ns():020d}_{uuid.uuid4()}.{queue}.msg"
        final = os.path.join(self.data_folder_out, name)
        partial = final + ".part"
        try:
            with open(partial, "wb") as f:
                f.write(str_to_bytes(dumps(payload)))
            os.replace(partial, final)
        except OSError as exc:
            raise ChannelError(f"Cannot add file {final!r} to directory") from exc


class Transport(filesystem.Transport):
    Channel = Channel
