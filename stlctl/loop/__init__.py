"""The alternating loop of the paper (Sec. IV): initial data, then cycles of model -> policy ->
collect (through the CBF filter) -> evaluate, resumable step by step.

:mod:`~stlctl.loop.plan` schedules the steps, :mod:`~stlctl.loop.steps` are the steps,
:class:`~stlctl.loop.context.RunContext` is what they work on, :class:`~stlctl.loop.seeds.Seeds`
names every random stream, :class:`~stlctl.loop.rundata.RunData` is one read of the data, and
:class:`~stlctl.loop.controller.SafeController` is the policy through the filter as deployed.
"""
