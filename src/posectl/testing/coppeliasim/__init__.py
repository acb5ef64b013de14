"""A test double of CoppeliaSim: the ZMQ remote API server (protocol 2) and a simulated P3DX.

CoppeliaSim cannot be installed where posectl's tests run; its Python client can.
This package answers that client over a real ZMQ socket exactly as CoppeliaSim 4.6+
does (CoppeliaRobotics/zmqRemoteApi, ``addOns/ZMQ remote API server.lua``), for the
part of the ``sim`` API a pose controller and a scene builder use:

- one REP socket on loopback; each message one CBOR map;
- ``zmqRemoteApi.require`` / ``zmqRemoteApi.info`` listing only the functions
  implemented here (the client's ``sim`` object then lacks the others);
- ``{ret: [...]}``, ``{err: "..."}`` with CoppeliaSim's message texts (prefixed with
  a Lua line number, as CoppeliaSim's are), ``No such function: NAME``;
- the protocol-1 reply to a request without ``uuid``, and optionally a whole
  protocol-1 server (CoppeliaSim 4.5.1 and earlier);
- per-client stepping levels: ``sim.setStepping`` nests and returns the previous
  level; ``sim.step`` answers ``_*wait*_``, the client answers ``_*executed*_``, and
  the reply comes once the simulation advanced exactly one step (at once when it is
  not running); ``sim.stopSimulation`` resets every client's level to 0 (a stop
  "from the GUI", :meth:`Standin.user_stop`, does not);
- start and stop take effect a few requests later, as CoppeliaSim's do (callers
  must poll ``sim.getSimulationState``); a stop restores the poses the objects had
  at the start (CoppeliaSim memorises them when the simulation starts, with its
  default "reset scene to initial state" on), so a pose set while stopped is the
  one restored;
- poses read and set as ``[x, y, z]``, Euler angles or ``[x, y, z, qx, qy, qz, qw]``
  (``sim.getObjectPose``/``sim.setObjectPose``), and read as a 3x4 matrix,
  relative to the world, the parent or another object; a model's children move
  with it. A robot's base set by a client is put back on the floor at the new x, y
  and heading (the floor's roll and pitch, its own height), where CoppeliaSim's
  physics would let it settle;
- an object tree with the P3DX model's paths (``/PioneerP3DX``,
  ``/PioneerP3DX/leftMotor``, ...; pre-4.3 names with ``legacy_names``),
  ``sim.loadModel``, dummies and primitive shapes, aliases, drawing objects;
- the model's stock script (Braitenberg, both motors at 2 rad/s every step,
  overriding external commands) unless the model's scripts are inactive or its
  script object was removed;
- behind it, the P3DX moving by its wheel speeds: exact arcs
  (:func:`posectl.backends.kinematic.integrate_arc`) over 5 ms physics steps, 50 ms
  simulation steps.

Failures to inject: :attr:`Standin.die_after_steps` (the process vanishes: no reply,
socket closed), :attr:`Standin.user_stop_after_steps` (the user presses stop),
``protocol=1`` (an old CoppeliaSim); "absent" is just a port nobody listens on.

Run one for a manual session::

    python -m posectl.testing.coppeliasim --port 23000

Its parts: :mod:`.constants` (``sim`` constants, error texts, the P3DX's numbers),
:mod:`.maths` (rotations), :mod:`.world` (the scene and the simulated P3DX),
:mod:`.sim_api` (the ``sim`` functions), :mod:`.server` (the ZMQ server, clients and
stepping, :class:`Standin`) and ``__main__`` (the command line).
"""

from __future__ import annotations

from .constants import P3DX_MODEL_FILE, StandinError
from .server import Standin, free_port

__all__ = ["P3DX_MODEL_FILE", "Standin", "StandinError", "free_port"]
