"""pter-lab: an interactive lab for the passive haptic interface P-TER.

The public surface, by layer (see README.md):

- ``pter_lab.physics``: :class:`~pter_lab.physics.device.Device`, the pure step
  :func:`~pter_lab.physics.dynamics.step`, the exact friction solver, the energy ledger.
- ``pter_lab.control``: the registry ``LAWS`` and ``make_law``; translators in
  ``pter_lab.control.translators.TRANSLATORS``.
- ``pter_lab.paths``: path geometry and files.
- :class:`~pter_lab.scenario.Scenario` and :class:`~pter_lab.session.Session`: the one
  simulation loop behind ``pter-lab run`` and ``pter-lab serve``.
"""

__version__ = "0.1.0"
