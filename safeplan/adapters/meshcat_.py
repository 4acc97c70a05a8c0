"""Thin adapter around meshcat (optional extra ``view``): a view as one offline HTML page.

meshcat's own ``Visualizer`` talks to a ZeroMQ server that it starts in a subprocess,
and its ``static_html()`` asks that server for the scene. None of that is used here:
the scene is built as meshcat *commands* (``SetObject``, ``SetTransform``,
``SetProperty``, ``SetAnimation`` from ``meshcat.commands``, lowered and packed with
msgpack exactly as the server would forward them), and the page replays those
recorded commands into meshcat's bundled viewer (``viewer/dist/main.min.js``, three.js
inside), which is inlined in the page. So writing a view starts no process and opens
no socket, and the page loads nothing from anywhere when opened: no network, no
server, one file.

The page adds, around meshcat's viewer: a legend of the palette's categories, a side
list of the named objects (hover one in the 3-D view to see its name: three.js's
raycaster, shipped in the same bundle), notes (the closest approach), and two hooks
read from the address's ``#`` part: ``#t=end`` / ``#t=SECONDS`` shows that moment of
the animation (paused), and ``#probe`` writes what the page holds (scene-graph paths,
rendered frames, a moving node's pose before and after stepping to the last frame) as
JSON into ``<pre id="safeplan-probe">`` for tests and scripts.
"""

from __future__ import annotations

import base64
import html
import json
import warnings
from pathlib import Path

import numpy as np

from safeplan.errors import MissingExtraError

__all__ = ["ROOT", "render_html", "viewer_script"]

#: the meshcat path every drawn node hangs under
ROOT = "meshcat"
#: frames per second of the recorded animation
FPS = 30


def _meshcat():
    try:
        # meshcat's package root imports its zmq server, which pyzmq calls deprecated;
        # no server is used here
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            import meshcat.animation as animation
            import meshcat.commands as commands
            import meshcat.geometry as geometry
            import meshcat.path as mpath
            import umsgpack
    except ImportError as exc:
        raise MissingExtraError("the 3-D view (safeplan view, --html)", "view") from exc
    return animation, commands, geometry, mpath, umsgpack


def viewer_script() -> str:
    """The text of meshcat's bundled viewer (three.js included), as shipped in its wheel."""
    _meshcat()
    import meshcat

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    if not path.is_file():
        raise MissingExtraError(
            f"the 3-D view (meshcat's viewer script {path} is missing: reinstall meshcat)",
            "view",
        )
    return path.read_text(encoding="utf-8")


def _segments(node: str) -> tuple[str, ...]:
    return (ROOT, *(s for s in node.split("/") if s))


def render_html(scene, palette) -> str:
    """The self-contained HTML page of a :class:`~safeplan.view.model.ViewScene`.

    Args:
        scene: the view.
        palette: category -> colour (``rgb``, ``opacity``, ``legend``, ``css``), the
            view stage's :data:`~safeplan.view.palette.PALETTE`.

    Raises:
        MissingExtraError: meshcat is not installed.
    """
    animation, commands, geometry, mpath, umsgpack = _meshcat()
    packed: list[bytes] = []

    def send(cmd) -> None:
        packed.append(umsgpack.packb(cmd.lower()))

    def path_of(node: str):
        return mpath.Path(_segments(node))

    # a plain white background and no axes at the origin: the scene's own colours stand out
    send(commands.SetProperty("visible", False, mpath.Path(("Background",))))
    send(commands.SetProperty("visible", False, mpath.Path(("Axes",))))
    for part in scene.parts:
        c = palette[part.category]
        material = geometry.MeshLambertMaterial(
            color=c.rgb,
            opacity=c.opacity,
            transparent=c.opacity < 1.0,
            depthWrite=c.opacity >= 1.0,
        )
        mesh = geometry.TriangularMeshGeometry(part.vertices, part.triangles)
        send(commands.SetObject(mesh, material, path_of(part.path)))
    for node, T in scene.poses.items():
        send(commands.SetTransform(np.asarray(T, float), path_of(node)))
    duration = 0.0
    if scene.times_s is not None and scene.tracks:
        anim = animation.Animation(default_framerate=FPS)
        frames = np.rint(np.asarray(scene.times_s, float) * FPS).astype(int)
        for node, Ts in scene.tracks.items():
            for k, T in zip(frames.tolist(), Ts, strict=True):
                anim.at_frame(_PathHolder(path_of(node)), k).set_transform(np.asarray(T))
        send(commands.SetAnimation(anim, play=True, repetitions=1))
        duration = float(frames[-1]) / FPS
    lo, hi = scene.bounds()
    page = {
        "labels": {f"{ROOT}/{p.path}": p.label for p in scene.parts},
        "centre": list(scene.target) if scene.target is not None else (0.5 * (lo + hi)).tolist(),
        "camera": [float(v) for v in scene.camera],
        "radius": max(0.5 * float(np.linalg.norm(hi - lo)), 0.05),
        "duration": duration,
        "probe_node": f"{ROOT}/{_first_animated(scene)}",
    }
    return _page(scene, packed, page, palette)


class _PathHolder:
    """What ``Animation.at_frame`` reads of a visualizer: its ``path``."""

    def __init__(self, path) -> None:
        self.path = path


def _first_animated(scene) -> str:
    return next(iter(scene.tracks), "")


def _page(scene, packed: list[bytes], page: dict, palette) -> str:
    legend = "".join(
        f'<div class="sp-row"><span class="sp-sw" style="background:{palette[c].css};'
        f'opacity:{max(palette[c].opacity, 0.55)}"></span>{html.escape(palette[c].legend)}</div>'
        for c in (c for c in palette if c in scene.categories)
    )
    notes = "".join(f'<div class="sp-note">{html.escape(n)}</div>' for n in scene.notes)
    entries = "".join(
        f'<div class="sp-row sp-entry" title="{html.escape(e.detail)}">'
        f'<span class="sp-sw" style="background:{palette[e.category].css}"></span>'
        f'<span class="sp-name">{html.escape(e.name)}</span>'
        + (f' <span class="sp-detail">{html.escape(e.detail)}</span>' if e.detail else "")
        + "</div>"
        for e in scene.entries
    )
    blobs = ",\n".join(f'"{base64.b64encode(b).decode("ascii")}"' for b in packed)
    script = viewer_script().replace("</script", "<\\/script")
    title = html.escape(scene.title)
    return _TEMPLATE.format(
        title=title,
        viewer=script,
        commands=blobs,
        page=json.dumps(page),
        legend=legend,
        notes=notes,
        entries=entries,
    )


_TEMPLATE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; font: 12px/1.35 sans-serif; background: #ffffff; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#sp-panel {{ position: fixed; left: 8px; top: 8px; max-width: 330px; max-height: 92vh;
  overflow: auto; background: rgba(255,255,255,0.88); border: 1px solid #ccd;
  border-radius: 4px; padding: 6px 8px; color: #223; }}
#sp-panel h1 {{ font-size: 13px; margin: 0 0 4px 0; }}
#sp-panel h2 {{ font-size: 12px; margin: 6px 0 2px 0; }}
.sp-row {{ white-space: nowrap; }}
.sp-sw {{ display: inline-block; width: 11px; height: 11px; margin-right: 5px;
  vertical-align: -1px; border: 1px solid #667; }}
.sp-detail {{ color: #556; }}
.sp-note {{ margin: 2px 0; }}
#sp-tip {{ position: fixed; display: none; pointer-events: none; background: #223;
  color: #fff; padding: 2px 5px; border-radius: 3px; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="sp-panel"><h1>{title}</h1>{notes}<h2>legend</h2>{legend}<h2>objects</h2>{entries}</div>
<div id="sp-tip"></div>
<pre id="safeplan-probe" style="display:none"></pre>
<script>
{viewer}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var safeplanCommands = [
{commands}
];
var safeplanPage = {page};
(function () {{
  function bytes(b64) {{
    var s = atob(b64), out = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) out[i] = s.charCodeAt(i);
    return out;
  }}
  for (var i = 0; i < safeplanCommands.length; i++) {{
    viewer.handle_command_bytearray(bytes(safeplanCommands[i]));
  }}
  var THREE = MeshCat.THREE;
  var c = safeplanPage.centre, r = safeplanPage.radius;
  var target = new THREE.Vector3(c[0], c[1], c[2]);
  var e = safeplanPage.camera;
  var eye = new THREE.Vector3(c[0] + e[0] * r, c[1] + e[1] * r, c[2] + e[2] * r);
  // safeplan's world is meshcat's root frame (z up); the camera rig's is three.js's
  viewer.scene.updateMatrixWorld(true);
  var rig = viewer.camera.parent;
  function toRig(v) {{ return rig.worldToLocal(viewer.scene.localToWorld(v.clone())); }}
  viewer.camera.position.copy(toRig(eye));
  viewer.controls.target.copy(toRig(target));
  viewer.camera.near = Math.max(r / 500, 0.001);
  viewer.camera.far = 50 * r + 10;
  viewer.controls.update();
  viewer.gui.open();
  var folders = viewer.gui.__folders || {{}};
  if (folders.Scene) folders.Scene.close();
  viewer.set_dirty();

  function nodeByPath(path) {{
    var parts = path.split("/"), node = viewer.scene_tree;
    for (var i = 0; i < parts.length; i++) {{
      node = node.children[parts[i]];
      if (node === undefined) return null;
    }}
    return node.object;
  }}
  function pathOf(obj) {{
    var names = [];
    for (var o = obj; o && o !== viewer.scene; o = o.parent) names.unshift(o.name);
    return names.join("/");
  }}
  function showTime(t) {{
    var a = viewer.animator;
    if (!a.actions.length) return;
    a.play(); a.pause();
    a.seek(t);
    a.display_progress(t);
    viewer.render();
  }}
  var hash = window.location.hash.replace(/^#/, "").split("&");
  var wantProbe = false;
  hash.forEach(function (h) {{
    if (h === "probe") wantProbe = true;
    var m = /^t=(.*)$/.exec(h);
    if (m) showTime(m[1] === "end" ? safeplanPage.duration : parseFloat(m[1]));
  }});

  // names on hover
  var tip = document.getElementById("sp-tip");
  var ray = new THREE.Raycaster(), mouse = new THREE.Vector2();
  viewer.renderer.domElement.addEventListener("mousemove", function (ev) {{
    var rect = viewer.renderer.domElement.getBoundingClientRect();
    mouse.x = ((ev.clientX - rect.left) / rect.width) * 2 - 1;
    mouse.y = -((ev.clientY - rect.top) / rect.height) * 2 + 1;
    ray.setFromCamera(mouse, viewer.camera);
    var root = nodeByPath("meshcat");
    var hits = root ? ray.intersectObject(root, true) : [];
    var label = null;
    for (var i = 0; i < hits.length && label === null; i++) {{
      var p = pathOf(hits[i].object.parent);
      if (p in safeplanPage.labels && hits[i].object.visible) label = safeplanPage.labels[p];
    }}
    if (label === null) {{ tip.style.display = "none"; return; }}
    tip.textContent = label;
    tip.style.left = (ev.clientX + 12) + "px";
    tip.style.top = (ev.clientY + 12) + "px";
    tip.style.display = "block";
  }});

  if (wantProbe) {{
    // draw (synchronously: WebGL renders on the call), then report what the page holds
    function probe() {{
      viewer.render();
      var paths = [];
      var root = nodeByPath("meshcat");
      if (root) root.traverse(function (o) {{ paths.push(pathOf(o)); }});
      var node = nodeByPath(safeplanPage.probe_node);
      function pose() {{
        if (!node) return null;
        viewer.scene.updateMatrixWorld(true);
        return Array.prototype.slice.call(node.matrixWorld.elements);
      }}
      showTime(0);
      var first = pose();
      showTime(safeplanPage.duration);
      var last = pose();
      var out = {{
        paths: paths,
        frames_rendered: viewer.renderer.info.render.frame,
        calls: viewer.renderer.info.render.calls,
        webgl: !!viewer.renderer.getContext(),
        duration: safeplanPage.duration,
        animation_actions: viewer.animator.actions.length,
        probe_node: safeplanPage.probe_node,
        pose_first: first,
        pose_last: last
      }};
      var pre = document.getElementById("safeplan-probe");
      pre.textContent = JSON.stringify(out);
      pre.setAttribute("data-done", "1");
    }}
    probe();
  }}
}})();
</script>
</body>
</html>
"""
