"""The auction's roles (§4.2.2) as small state machines over one robot's
:class:`~controllers.planner.roles.state.AuctionState`: ``free``, ``candidate``, ``solo``,
``manager``, ``worker``; ``lock`` is the robot's own lock on a (sub)task, ``output`` what the
planner tells the behaviors. :mod:`controllers.planner.auction` steps them."""
