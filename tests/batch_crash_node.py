"""A test-only node type for tests/test_batch.py: it kills its own worker process the first time it
runs (exactly once per marker file, claimed with O_EXCL), then passes its image through.

Workers import it by module name through Dask's `preload` (and `nodeibl batch --preload`), so it
must stay importable as `batch_crash_node` from the tests folder; it is never part of the package.
`@register` puts it in the importing process's catalogue: BUILTINS in a worker; in the batch client
(the test process) `batch.import_preload` redirects it into `batch.PRELOADED`, so BUILTINS stays as built.
"""

from __future__ import annotations

import os
import signal
from typing import Any

from batch_node_base import PassThroughTestNode

from nodeibl.params import String
from nodeibl.registry import register


@register
class KillWorkerOnce(PassThroughTestNode):
    type_name = "TestKillWorkerOnce"
    doc = "Kill the running process (SIGKILL) if the marker file does not exist yet; else pass through."
    params = (String("marker", "", "absolute path of the marker file recording the kill"),)

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        try:
            fd = os.open(params["marker"], os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            return {"image": inputs["image"]}
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        os.kill(os.getpid(), signal.SIGKILL)
        raise RuntimeError("unreachable: SIGKILL was sent to this process")
