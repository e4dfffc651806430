"""The companion computer (the paper's Jetson Nano): the method of §IV in a closed loop.

* :mod:`~bench.companion.samples` (the arms' sample; the flight controller's,
  :class:`~bench.devices.vehicle.flight_sample.FlightSample`, comes with its link from the devices layer),
  :mod:`~bench.companion.estimator` (eq 11-14 over gated hover windows), :mod:`~bench.companion.decision`
  (the decision object: samples in, actions out, no I/O);
* :mod:`~bench.companion.shell` (the loop over the flight controller's link,
  :class:`~bench.devices.vehicle.companion_link.CompanionLink`, and the Dynamixel driver, with the
  records), :mod:`~bench.companion.open` (open the devices and run, as ``bench companion`` does);
* :mod:`~bench.companion.lockstep` (the decision object inside the lockstep simulation).

See ``docs/companion.md``.
"""
