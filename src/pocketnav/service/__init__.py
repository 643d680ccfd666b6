"""The positioning service (``pocketnav serve``): an ASGI app over :mod:`pocketnav.live`
(:mod:`pocketnav.service.app`), its sessions and checkpoints (:mod:`pocketnav.service.sessions`)
and the client that replays a logfile into it (:mod:`pocketnav.service.replay`)."""

from pocketnav.service.app import create_app, plan_of
from pocketnav.service.sessions import Limits

__all__ = ["create_app", "plan_of", "Limits"]
