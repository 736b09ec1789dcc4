"""Tasks on the robot: a task is data (tasks/task.py), the robot is one client of the engine.

    from treetamp.tasks import Task, register, symbolic
    task = register(Task(name="wipe", domain=HERE / "domain.pddl", streams=HERE / "stream.pddl",
                         stream_map=lambda robot: {...}, replay={"wipe": replay_wipe}))

Helpers a task author needs: `get_task`, `registered`; `Robot` (what a stream map gets),
`robot_problem` (a scene under a task -> the engine problem), `check_goal`,
`plan_segments` / `check_plan` (validate a plan), `make_policy` (the learned or random
policy on a World). docs/GUIDE.md walks through one.
"""
from treetamp.tasks.task import DEFAULT, Task, get_task, register, registered, symbolic

__all__ = ["DEFAULT", "Task", "get_task", "register", "registered", "symbolic", "Robot",
           "robot_problem", "check_goal", "plan_segments", "check_plan", "make_policy"]


def __getattr__(name):
    # The heavier helpers load on first use: `import treetamp.tasks` stays cheap.
    if name == "Robot":
        from treetamp.tasks.robot import Robot
        return Robot
    if name in ("robot_problem", "check_goal"):
        from treetamp.tasks import build
        return getattr(build, name)
    if name in ("plan_segments", "check_plan"):
        from treetamp.tasks import replay
        return getattr(replay, name)
    if name == "make_policy":
        from treetamp.planner import make_policy
        return make_policy
    raise AttributeError(name)
