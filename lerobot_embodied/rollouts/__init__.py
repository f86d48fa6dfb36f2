"""Episode rollouts as independent, seeded units, run in this process (``backend=serial``) or on Ray workers
(``backend=ray workers=N [ray_address=HOST:PORT]``).

* :mod:`.episodes`: the one per-episode function both backends run (policy + env + seed -> record), the worker
  state (an env and the policies it loaded, each once) and the serial backend.
* :mod:`.ray_backend`: the same workers as Ray actors; results come back as they finish, a killed worker's episode
  is retried on its restarted actor, and the driver keeps every record keyed (no episode counted twice).
* :mod:`.backends`: the front door's ``backend=`` / ``workers=`` / ``ray_address=`` keys and the error naming the
  ``ray`` extra when Ray is missing.
* :mod:`.evaluate`: ``lerobot eval backend=serial|ray``: seeded episodes, ``episodes.jsonl``, the summary with the
  Wilson interval and the do-nothing floor.

The driver is the only writer (``episodes.jsonl``, a LeRobotDataset); workers return records and never write.
"""
