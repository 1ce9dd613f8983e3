"""Interactive viewing: ``mspp view`` (a glfw window with an imgui panel) and the Jupyter widget
:class:`mspp.Viewer`.

The pipeline's last stage: the scene objects of :mod:`mspp.scene` are edited by mouse and panel
(:mod:`.controls`, :mod:`.state`), drawn by :class:`mspp.Renderer` on the window's own OpenGL
context (:mod:`.app`), the panel drawn by Dear ImGui (:mod:`.panel`, :mod:`.tfeditor`).
:mod:`.script` replays recorded events for the tests; :mod:`.series` reads time series;
:mod:`.notebook` is the widget. The GUI packages (glfw, imgui-bundle, jupyter_rfb, ipywidgets)
are imported only by the modules that need them, so ``import mspp`` stays light.
"""
