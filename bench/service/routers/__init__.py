"""The service's routes, one :class:`fastapi.APIRouter` per resource; each route parses and calls.

* :mod:`.page` - the operator page at ``/`` and its ``/static`` files;
* :mod:`.devices` - ``/api/devices`` (state, health, a probe) and ``/api/estop``;
* :mod:`.trials` - ``/api/trials`` (a hover or grasp flight) and ``/api/sweeps`` (the hover grid);
* :mod:`.calibrations` - ``/api/calibrations`` (a stand sweep as a job; the store) and a job's plot;
* :mod:`.jobs` - ``/api/jobs`` (the history, one job, cancel) and ``/api/specs``;
* :mod:`.recordings` - ``/api/recordings`` (list, download, the .rrd, delete);
* :mod:`.params` - ``/api/params`` (the vehicle's firmware parameters: diff, push, pull);
* :mod:`.live` - ``WS /api/live``, the live telemetry stream.

Who may call what is the route's dependency (:mod:`bench.service.auth`); what it works on comes
from :mod:`bench.service.dependencies`; the work is done below, in the functions the CLI calls.
"""
