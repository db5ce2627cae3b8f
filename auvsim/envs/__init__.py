"""Gymnasium environments of the INFANTE (the ``gym`` extra: ``pip install 'auvsim[gym]'``).

Importing this package registers (``gymnasium.register``):

==========================  ===================================  ==========================
id                          class                                default scenario
==========================  ===================================  ==========================
``auvsim/Heading-v0``       :class:`~.tracking.HeadingEnv`       ``steering`` (paper §5.1)
``auvsim/Depth-v0``         :class:`~.tracking.DepthEnv`         ``depth`` (envs/scenarios)
``auvsim/PathFollowing-v0`` :class:`~.tracking.PathFollowingEnv` ``path_helix``
``auvsim/Waypoints-v0``     :class:`~.tracking.WaypointsEnv`     ``waypoints`` (envs/scenarios)
==========================  ===================================  ==========================

``auvsim/Heading-v0`` also has the fleet as its vector environment
(:class:`~.vector.HeadingVectorEnv`, ``gymnasium.make_vec(..., vectorization_mode=
"vector_entry_point")``; split over worker processes, one sub-fleet each:
:class:`~.split.SplitVectorEnv`). Make one with ``gymnasium.make("auvsim/Heading-v0",
scenario=..., episode_s=...)`` after ``import auvsim.envs``, or in one call as
``gymnasium.make("auvsim.envs:auvsim/Heading-v0")``. docs/learning.md has the spaces,
rewards, termination and the learner.
"""

from __future__ import annotations

try:
    import gymnasium
except ModuleNotFoundError as exc:  # the optional extra is missing
    raise ModuleNotFoundError(
        "auvsim.envs needs gymnasium (the optional extra): pip install 'auvsim[gym]'"
    ) from exc

#: Registered ids: (id, environment class, vector environment class or None).
ENVIRONMENTS = (
    ("auvsim/Heading-v0", "HeadingEnv", "HeadingVectorEnv"),
    ("auvsim/Depth-v0", "DepthEnv", None),
    ("auvsim/PathFollowing-v0", "PathFollowingEnv", None),
    ("auvsim/Waypoints-v0", "WaypointsEnv", None),
)

for _id, _env, _vector in ENVIRONMENTS:
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point=f"auvsim.envs.tracking:{_env}",
            vector_entry_point=None if _vector is None else f"auvsim.envs.vector:{_vector}",
        )
