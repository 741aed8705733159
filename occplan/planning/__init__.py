"""The planner (section 5's design questions): camera candidates, the convex placement relaxation,
racing configurations through the engine, and the recommendation with its trade-offs.

May import: `occplan.engine` and everything below it.
"""
