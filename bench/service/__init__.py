"""``bench serve``: the bench as a web service (FastAPI), over the same functions the CLI calls.

* :mod:`.config` - what the service was started with (host, token, backend, data folder);
* :mod:`.store` - the job history in SQLite (SQLAlchemy 2, a schema version and its migrations);
* :mod:`.jobs` - one job at a time per device, run on a thread of its own, cancellable;
* :mod:`.devices` - the backend (simulated, hardware, replay): where each device is, its health, the e-stop;
* :mod:`.live` - the live telemetry stream (WebSocket, ~20 Hz, a slow client is dropped);
* :mod:`.models` - the request and response bodies (pydantic), with the OpenAPI examples;
* :mod:`.runners` - each job's work, over the functions the CLI calls; :mod:`.params` - the
  vehicle's parameters; :mod:`.estop` - the e-stop;
* :mod:`.api` - ``create_app``: the state, the lifespan, the error handlers, the routers;
* :mod:`.routers` - one router per resource; :mod:`.auth` - the token checks as dependencies;
  :mod:`.dependencies` - the shared state and the things a path names, for the routes;
  :mod:`.problems` - every error as one line and its field;
* ``static/`` - the operator page at ``/``.
"""
