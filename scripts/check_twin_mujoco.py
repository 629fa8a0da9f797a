"""Checks the twin's files with MuJoCo's own Python bindings (mujoco==3.17.0), as a MuJoCo user
would open them; not part of CI.

  python3 -m venv /tmp/venv && /tmp/venv/bin/pip install mujoco==3.17.0 numpy
  glassgrasp scene --scene default --out /tmp/d
  glassgrasp twin export --scene /tmp/d/scene.json --out /tmp/d/scene.xml
  glassgrasp twin bench --scene /tmp/d/scene.json --grasps-out /tmp/d/ref.npy
  glassgrasp twin run --scene /tmp/d/scene.json --grasps /tmp/d/ref.npy --out /tmp/d/out.json \
      --trajectory /tmp/d/traj.json --trajectory-every 1
  /tmp/venv/bin/python scripts/check_twin_mujoco.py /tmp/d/scene.xml /tmp/d/traj.json

1. The model opened at qpos0 with every control 0 (what `python -m mujoco.viewer` does) rests:
   no body moves more than 0.1 mm in 2 s.
2. Every recorded trial replays step for step from its controls: reset, qpos/qvel/ctrl (and the
   mocap pose) of frame 0, mj_forward, then per frame its ctrl and `every` mj_step calls; the
   final qpos and qvel must equal the recorded ones bit for bit when `every` is 1.
"""
import json
import sys

import mujoco
import numpy as np


def main(xml_path: str, traj_path: str) -> None:
    model = mujoco.MjModel.from_xml_path(xml_path)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = data.xpos.copy()
    for _ in range(1000):
        mujoco.mj_step(model, data)
    moved = float(np.abs(data.xpos - start).max())
    print(f"qpos0, ctrl 0: largest body displacement after 2 s {moved:.2e} m")
    assert moved < 1e-4, "the model does not rest at qpos0"

    for traj in json.load(open(traj_path)):
        data = mujoco.MjData(model)
        first = traj["frames"][0]
        data.qpos[:] = first["qpos"]
        data.qvel[:] = first["qvel"]
        data.ctrl[:] = first["ctrl"]
        if first["mocap"]:
            data.mocap_pos[0] = first["mocap"][:3]
            data.mocap_quat[0] = first["mocap"][3:]
        mujoco.mj_forward(model, data)
        for frame in traj["frames"][1:]:
            data.ctrl[:] = frame["ctrl"]
            if frame["mocap"]:
                data.mocap_pos[0] = frame["mocap"][:3]
                data.mocap_quat[0] = frame["mocap"][3:]
            for _ in range(traj["every"]):
                mujoco.mj_step(model, data)
        last = traj["frames"][-1]
        err = max(float(np.abs(data.qpos - last["qpos"]).max()), float(np.abs(data.qvel - last["qvel"]).max()))
        print(f"trial {traj['grasp_index']}: {len(traj['frames'])} frames, largest |replay - record| {err:.3g}")
        if traj["every"] == 1:
            assert err == 0.0, "the replay differs from the record"


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
