"""What occplan hands to people and programs: figures, the report (HTML, Markdown), JSON
serialisation of plans and summaries, the drawing and Markdown of the paper's figures, number
formatting.

May import: `occplan.planning`, `occplan.engine` and everything below them. Never imported by them.
"""
