"""``mspp serve``: the interactive view in a web browser.

The pipeline's last stage, as :mod:`mspp.viewer` is, for a browser instead of a window: a page
of plain JavaScript (``static/``, no build step) draws the frames the server streams over a
websocket and sends the mouse, the keys and the panel's controls back.

- :mod:`.session`: one browser's view, with no GL and no networking: the window viewer's
  :class:`~mspp.viewer.state.ViewerState` and mouse arithmetic (:mod:`mspp.viewer.controls`),
  the messages a page may send, and which frame to draw next (a reduced JPEG while the user
  drags, a full-size PNG once still, as ParaView Web and vtk.js's RemoteView do);
- :mod:`.worker`: the one thread that owns the GL context and renders every session's frames
  in turn, so the event loop never waits on llvmpipe;
- :mod:`.server`: the aiohttp application (the page, its token, the websocket, the frame
  loop that drops frames a slow client has no room for) and :func:`.server.serve`.

aiohttp is imported only here (``pip install "mspp[serve]"``).
"""
