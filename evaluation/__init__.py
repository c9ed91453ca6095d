"""Experiments, runners, results, reports and the ``airsar`` command line, in rooms by job:
``specification`` (experiment files), ``running`` (episodes, tasks, the runner), ``results``
(the store, summaries, reports, replays, certified bounds), ``learning`` (training learned
drones), ``people`` (people in the loop, ``airsar play``, fitting their models), ``bench``
(the timings) and ``cli``."""

from airsar_marl.moved_modules import alias_moved_modules

#: the exit status of a command stopped by Ctrl-C or SIGTERM (128 + SIGINT, as shells use)
INTERRUPTED_STATUS = 130

#: module paths of earlier releases, and where their names live now (imported by an old
#: path, a module warns once, with a MovedModuleWarning, and gives the new one's names)
MOVED_MODULES: dict[str, tuple[str, ...]] = {
    "evaluation.experiment": ("evaluation.specification.experiment",),
    "evaluation.scenarios": ("evaluation.specification.scenarios",),
    "evaluation.tasks": ("evaluation.running.tasks",),
    "evaluation.runner": ("evaluation.running.runner",),
    "evaluation.episode": ("evaluation.running.episode",),
    "evaluation.store": ("evaluation.results.store",),
    "evaluation.statistics": ("evaluation.results.statistics",),
    "evaluation.summary": ("evaluation.results.summary",),
    "evaluation.policy_labels": ("evaluation.results.policy_labels",),
    "evaluation.reports": ("evaluation.results.reports",),
    "evaluation.replay": ("evaluation.running.replay",),
    "evaluation.certified_bounds": ("evaluation.results.certified_bounds",),
    "evaluation.training": ("evaluation.learning.training",),
    "evaluation.imitation": ("evaluation.learning.imitation",),
    "evaluation.fit_people": ("evaluation.people.fitting",),
    "evaluation.pomdp_py_baseline": ("evaluation.bench.pomdp_py_baseline",),
    "evaluation.play": ("evaluation.people",),
    "evaluation.play.protocol": ("evaluation.people.protocol",),
    "evaluation.play.server": ("evaluation.people.server",),
    "evaluation.play.session": ("evaluation.people.session",),
}
alias_moved_modules(MOVED_MODULES)
