"""Batched GL items of the 3D view beyond pyqtgraph's own: screen-space rings, outlined discs and
hollow squares.

Both are `GLScatterPlotItem`s (one item, (N, 3) float32 positions, per-point colours and sizes in
device pixels) with a different fragment shader, so a hundred markers cost one draw call and stay
the same size on screen at any zoom, as handles should. pyqtgraph draws every point sprite through
the item's `getShaderProgram()`; each subclass compiles and caches its own program (shared between
views when AA_ShareOpenGLContexts is set, like pyqtgraph's).
"""

from __future__ import annotations

from typing import ClassVar

from OpenGL import GL
from OpenGL.GL import shaders
from pyqtgraph.opengl import GLScatterPlotItem
from pyqtgraph.Qt import QtGui

_VERTEX_BODY = """
uniform float u_scale;
uniform mat4 u_modelview;
uniform mat4 u_mvp;
IN vec4 a_position;
IN vec4 a_color;
IN float a_size;
OUT vec4 v_color;
OUT float v_size;
void main() {
    gl_Position = u_mvp * a_position;
    v_color = a_color;
    gl_PointSize = a_size;
    if (u_scale != 0.0) {
        vec4 cpos = u_modelview * a_position;
        gl_PointSize /= length(cpos.xyz) * u_scale;
    }
    v_size = gl_PointSize;
}
"""

# Both sprites start alike: `r` is the distance from the sprite's centre in [-1, 1]
# coordinates and `fw` one pixel there, for anti-aliased edges.
_SPRITE_PRELUDE = """
IN vec4 v_color;
IN float v_size;
void main() {
    vec2 xy = (gl_PointCoord - 0.5) * 2.0;
    float r = length(xy);
    float fw = 2.0 / max(v_size, 1.0);
"""

_RING_FRAGMENT_BODY = (
    _SPRITE_PRELUDE
    + """    float inner = 1.0 - 2.6 * fw;            // a band about 2.6 px wide
    float a = clamp((1.0 - r) / fw, 0.0, 1.0) * clamp((r - inner) / fw, 0.0, 1.0);
    if (a <= 0.0) discard;
    FRAGCOLOR = vec4(v_color.rgb, v_color.a * a);
}
"""
)

_DISC_FRAGMENT_BODY = (
    _SPRITE_PRELUDE
    + """    float a = clamp((1.0 - r) / fw, 0.0, 1.0);
    if (a <= 0.0) discard;
    // a dark rim of about 1.5 px keeps a light marker legible over light bones
    float rim = clamp((r - (1.0 - 2.5 * fw)) / fw, 0.0, 1.0);
    vec3 rgb = mix(v_color.rgb, v_color.rgb * 0.25, rim);
    FRAGCOLOR = vec4(rgb, v_color.a * a);
}
"""
)


# A square outline (the sprite's edge, a band about 3 px wide) with a dark line inside it, so a
# planted foot point reads as a different shape from the round effectors and goals over it.
_SQUARE_FRAGMENT_BODY = (
    _SPRITE_PRELUDE
    + """    float d = max(abs(xy.x), abs(xy.y));
    float inner = 1.0 - 3.2 * fw;
    float a = clamp((1.0 - d) / fw, 0.0, 1.0) * clamp((d - inner + fw) / fw, 0.0, 1.0);
    if (a <= 0.0) discard;
    float rim = clamp((inner + 1.2 * fw - d) / fw, 0.0, 1.0);
    vec3 rgb = mix(v_color.rgb, v_color.rgb * 0.25, rim);
    FRAGCOLOR = vec4(rgb, v_color.a * a);
}
"""
)


def _sources(vertex: str, fragment: str) -> tuple[str, dict[int, str]]:
    """GLSL version header and sources for the current context (core 1.40 / ES 3.00 / 1.20)."""
    ctx = QtGui.QOpenGLContext.currentContext()
    fmt = ctx.format()
    if ctx.isOpenGLES():
        modern = fmt.version() >= (3, 0)
        header = "#version 300 es\nprecision mediump float;\n" if modern else "#version 100\n"
    else:
        modern = fmt.version() >= (3, 1)
        header = "#version 140\n" if modern else "#version 120\n"
    if modern:
        vs = vertex.replace("IN ", "in ").replace("OUT ", "out ")
        fs = "out vec4 fragColor;\n" + fragment.replace("IN ", "in ").replace(
            "FRAGCOLOR", "fragColor"
        )
    else:
        vs = vertex.replace("IN ", "attribute ").replace("OUT ", "varying ")
        fs = fragment.replace("IN ", "varying ").replace("FRAGCOLOR", "gl_FragColor")
        if ctx.isOpenGLES():
            fs = "precision mediump float;\n" + fs
    return header, {GL.GL_VERTEX_SHADER: vs, GL.GL_FRAGMENT_SHADER: fs}


class _SpriteItem(GLScatterPlotItem):
    """A scatter item whose point sprites are shaded by `_FRAGMENT` instead of a plain disc."""

    _FRAGMENT: ClassVar[str] = ""
    _program: ClassVar[int | None] = None

    def __init__(self, **kwds):
        kwds.setdefault("glOptions", "translucent")
        super().__init__(**kwds)

    @classmethod
    def getShaderProgram(cls) -> int:  # noqa: N802 (pyqtgraph's name)
        if cls._program is not None:
            return cls._program
        header, sources = _sources(_VERTEX_BODY, cls._FRAGMENT)
        compiled = [shaders.compileShader([header, src], kind) for kind, src in sources.items()]
        program = shaders.compileProgram(*compiled)
        # pyqtgraph feeds attributes by location: 0 position, 1 colour, 2 size
        GL.glBindAttribLocation(program, 0, "a_position")
        GL.glBindAttribLocation(program, 1, "a_color")
        GL.glBindAttribLocation(program, 2, "a_size")
        GL.glLinkProgram(program)
        cls._program = program
        return program


class RingItem(_SpriteItem):
    """Hollow rings of constant screen size: effectors, instantaneous goals."""

    _FRAGMENT = _RING_FRAGMENT_BODY
    _program = None


class DiscItem(_SpriteItem):
    """Solid discs with a dark rim: goal markers, joints that must read over bones."""

    _FRAGMENT = _DISC_FRAGMENT_BODY
    _program = None


class SquareItem(_SpriteItem):
    """Hollow squares of constant screen size: foot points while they are planted."""

    _FRAGMENT = _SQUARE_FRAGMENT_BODY
    _program = None
