"""The telemetry contract and its MCAP tooling.

- ``proto/*.proto`` and ``gen/`` (``make protos``): the message definitions, units in names;
  ``messages``: every message class in one import.
- ``topics``: the catalogue (topic -> message type, rate, producer); ``topics_doc`` renders
  docs/topics.md from it.
- ``recorder`` (``Recorder``), ``metadata`` (``standard_metadata``): writing, crash-safe;
  ``mcap_writer``: the fast chunked MCAP writer underneath; ``schemas``: embedded schemas.
- ``reader`` (``open_recording``), ``scan`` (front-to-back reading of damaged files),
  ``recover``: reading back, also after a crash; ``listing``: a folder's recordings with their summaries.
- ``replay``: paced replay and command checking for the recorded-log device backends.
"""
