"""A torque-limited pendulum swing-up written as a scene folder, for the tests that pose one: a 1 m, 1 kg rod
on a hinge with one motor limited to |u| <= ``limit``, from hanging at rest to upright at rest, least effort."""

from __future__ import annotations

from pathlib import Path

MJCF = """<mujoco model="pendulum">
  <option gravity="0 0 -9.81"/>
  <worldbody>
    <body name="pole">
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom type="capsule" fromto="0 0 0 0 0 -1" size="0.02" mass="1"/>
    </body>
  </worldbody>
  <actuator><motor name="torque" joint="hinge" ctrllimited="true" ctrlrange="-{limit} {limit}"/></actuator>
</mujoco>
"""

SCENE = """[character]
type = "mjcf"
model = "pendulum.xml"
[time]
duration = {duration}
samples = {samples}
[[constraint]]
type = "pose"
at = "start"
value = [0.0]
[[constraint]]
type = "pose"
at = "end"
value = [3.141592653589793]
[[constraint]]
type = "rest"
at = "start"
[[constraint]]
type = "rest"
at = "end"
[[constraint]]
name = "limit"
type = "torque_bound"
[[objective]]
type = "effort"
"""


def swing_up(folder: Path, limit: float, duration: float, samples: int) -> Path:
    """Write folder/pendulum.xml and folder/s.toml; returns the scene's path."""
    (folder / "pendulum.xml").write_text(MJCF.format(limit=limit))
    (folder / "s.toml").write_text(SCENE.format(duration=duration, samples=samples))
    return folder / "s.toml"
