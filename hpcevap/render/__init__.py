"""Surfaces and pictures of the liquid (paper §7): implicit surface, marching cubes, ray casting, ParaView.

See docs/rendering.md. ``hpcevap render RUN_DIR`` is ``hpcevap.render.command``.
"""
