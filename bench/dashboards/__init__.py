"""Dashboards (faces): recordings replayed in Rerun with the bench's entity layout and blueprints.

- :mod:`.replay` — ``bench replay``: read recordings, convert, save / show / serve;
- :mod:`.rrd_cache` — the ``.rrd`` kept beside a recording: made on first asking, atomically;
- :mod:`.run` — one recording read by topic, its vehicle and its clocks;
- :mod:`.flight`, :mod:`.stand` — the topics of each dashboard as Rerun entities;
- :mod:`.events` — the moments a dashboard marks and ``--align`` aligns on;
- :mod:`.columns` — the converted data, sent by columns (or row by row, the benchmark's baseline);
- :mod:`.layout` — every entity path and timeline; :mod:`.blueprints` — the saved layouts;
- :mod:`.style` — colours and series names.
"""
