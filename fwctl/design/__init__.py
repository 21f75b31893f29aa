"""Controller design: PID cascade, LQR and linear MPC, all behind one :class:`Controller` protocol."""

from fwctl.design.protocol import Controller

__all__ = ["Controller"]
