// toonbake view: raw WebGL2, no network. CONFIG (JSON) and the base64 blobs
// are inlined by toonbake/viewer.py; SHADERS holds the GLSL sources.
"use strict";
(async function () {
  const fail = (e) => {
    window.__toonbakeError = String(e && e.message ? e.message : e);
    const box = document.getElementById("error");
    if (box) box.textContent = "toonbake: " + window.__toonbakeError;
  };
  try {
    await main();
  } catch (e) {
    fail(e);
  }

  async function blob(name) {
    // Each blob is zlib-compressed bytes in base64 (DecompressionStream: no request).
    const text = document.getElementById("blob-" + name).textContent.trim();
    const bin = atob(text);
    const bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
    return await new Response(stream).arrayBuffer();
  }

  async function main() {
    const C = JSON.parse(document.getElementById("config").textContent);
    const S = JSON.parse(document.getElementById("shaders").textContent);
    const canvas = document.getElementById("view");
    const gl = canvas.getContext("webgl2", { preserveDrawingBuffer: true, antialias: false, premultipliedAlpha: false, alpha: true });
    if (!gl) throw new Error("no WebGL2");
    if (!gl.getExtension("EXT_color_buffer_float")) throw new Error("no EXT_color_buffer_float (float render targets)");
    const W = C.width, H = C.height;

    function program(vs, fs) {
      const p = gl.createProgram();
      for (const [type, src] of [[gl.VERTEX_SHADER, vs], [gl.FRAGMENT_SHADER, fs]]) {
        const s = gl.createShader(type);
        gl.shaderSource(s, src);
        gl.compileShader(s);
        if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error("shader: " + gl.getShaderInfoLog(s));
        gl.attachShader(p, s);
      }
      gl.linkProgram(p);
      if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error("link: " + gl.getProgramInfoLog(p));
      return p;
    }
    function texture(internal, format, type, w, h, data) {
      const t = gl.createTexture();
      gl.bindTexture(gl.TEXTURE_2D, t);
      gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
      gl.texImage2D(gl.TEXTURE_2D, 0, internal, w, h, 0, format, type, data);
      // texelFetch only; integer and float textures need NEAREST to be complete.
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
      gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
      return t;
    }
    const f32 = async (n) => new Float32Array(await blob(n));
    const half = async (n) => new Uint16Array(await blob(n));

    // Mesh (de-indexed) and its tables.
    const mesh = program(S.vert, S.frag);
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    for (const [name, size] of [["position", 3], ["uv", 2], ["normal", 3], ["face", 1]]) {
      const loc = gl.getAttribLocation(mesh, "a_" + name);
      const buf = gl.createBuffer();
      gl.bindBuffer(gl.ARRAY_BUFFER, buf);
      gl.bufferData(gl.ARRAY_BUFFER, await f32(name), gl.STATIC_DRAW);
      if (loc < 0) continue;
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, size, gl.FLOAT, false, 0, 0);
    }
    const count = C.faces * 3;
    const faceNormals = texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, C.face_width, C.face_height, await f32("face_normals"));
    const faceIds = texture(gl.RGBA32I, gl.RGBA_INTEGER, gl.INT, C.face_width, C.face_height, new Int32Array(await blob("face_ids")));
    // The program's textures (toonbake.live.inputs) and one packed ramp per picker entry.
    const tex = {};
    for (const [name, [w, h, kind]] of Object.entries(C.textures)) {
      tex[name] = kind === "half" ? texture(gl.RGBA16F, gl.RGBA, gl.HALF_FLOAT, w, h, await half(name))
        : texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, w, h, await f32(name));
    }
    const dummy = texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, 1, 1, new Float32Array([1, 1, 1, 1]));

    // Render targets: pass 1's four buffers, then three outline stages.
    function target(textures) {
      const fb = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
      textures.forEach((t, i) => gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0 + i, gl.TEXTURE_2D, t, 0));
      gl.drawBuffers(textures.map((_, i) => gl.COLOR_ATTACHMENT0 + i));
      return fb;
    }
    const gColour = texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, W, H, null);
    const gPosition = texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, W, H, null);
    const gNormal = texture(gl.RGBA32F, gl.RGBA, gl.FLOAT, W, H, null);
    const gFace = texture(gl.R32I, gl.RED_INTEGER, gl.INT, W, H, null);
    const gbuffer = target([gColour, gPosition, gNormal, gFace]);
    const depth = gl.createRenderbuffer();
    gl.bindRenderbuffer(gl.RENDERBUFFER, depth);
    gl.renderbufferStorage(gl.RENDERBUFFER, gl.DEPTH_COMPONENT32F, W, H);
    gl.framebufferRenderbuffer(gl.FRAMEBUFFER, gl.DEPTH_ATTACHMENT, gl.RENDERBUFFER, depth);
    if (gl.checkFramebufferStatus(gl.FRAMEBUFFER) !== gl.FRAMEBUFFER_COMPLETE) throw new Error("G-buffer incomplete");
    const stages = [0, 1, 2].map(() => texture(gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, W, H, null));
    const stageTargets = stages.map((t) => target([t]));
    const outline = program(S.quad, S.outline);
    const quad = gl.createVertexArray();

    // Crease edges: one instanced quad each (crease.vert), their coverage
    // max-blended into one more target that outline stage 3 composites.
    const crease = program(S.crease_vert, S.crease_frag);
    const creaseVao = gl.createVertexArray();
    gl.bindVertexArray(creaseVao);
    const creaseBuf = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, creaseBuf);
    gl.bufferData(gl.ARRAY_BUFFER, await f32("creases"), gl.STATIC_DRAW);
    for (const [name, offset] of [["a_p0", 0], ["a_p1", 12]]) {
      const loc = gl.getAttribLocation(crease, name);
      if (loc < 0) continue;
      gl.enableVertexAttribArray(loc);
      gl.vertexAttribPointer(loc, 3, gl.FLOAT, false, 24, offset);
      gl.vertexAttribDivisor(loc, 1);
    }
    gl.bindVertexArray(null);
    const creaseCoverage = texture(gl.RGBA8, gl.RGBA, gl.UNSIGNED_BYTE, W, H, null);
    const creaseTarget = target([creaseCoverage]);

    // Camera: preview's matrices until the user moves it, then the same
    // formulas (toonbake.billboard.view_basis, preview framing) from JS.
    const state = {
      az: C.camera.azimuth, el: C.camera.elevation, zoom: 1.0, moved: false,
      light: C.light.slice(0, 3), ramp: 0, edges: C.has_edge_ramp, outline: C.outline, creases: C.creases.on && C.creases.count > 0,
    };
    const axes = C.axes;  // the up frame (toonbake.conventions.up_frame)
    const add = (a, b, s) => a.map((v, i) => v + s * b[i]);
    const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    const normalize = (a) => { const l = Math.hypot(...a); return a.map((v) => v / l); };
    function direction(az, el) {
      const r = Math.PI / 180, sa = Math.sin(az * r), ca = Math.cos(az * r), se = Math.sin(el * r), ce = Math.cos(el * r);
      return [0, 1, 2].map((i) => ce * (sa * axes.R[i] + ca * axes.F[i]) + se * axes.U[i]);
    }
    function angles(d) {
      d = normalize(d);
      const el = Math.asin(Math.max(-1, Math.min(1, dot(d, axes.U)))) * 180 / Math.PI;
      const x = dot(d, axes.R), y = dot(d, axes.F);
      return [Math.hypot(x, y) < 1e-12 ? 0 : ((Math.atan2(x, y) * 180 / Math.PI) % 360 + 360) % 360, el];
    }
    function matrices() {
      if (!state.moved) return C.matrices;
      const r = Math.PI / 180, sa = Math.sin(state.az * r), ca = Math.cos(state.az * r);
      const dir = direction(state.az, state.el);
      const right = [0, 1, 2].map((i) => ca * axes.R[i] - sa * axes.F[i]);
      return C.projection === "perspective" ? frame(dir, right, cross(dir, right), C.camera.distance * state.zoom, C.camera.half_extent)
        : frame(dir, right, cross(dir, right), 2 * C.camera.radius, C.camera.half_extent * state.zoom);
    }
    // Column-major view and projection (viewer.camera_matrices in Python).
    function frame(dir, right, up, distance, halfExtent) {
      const c = C.camera.centre, R = C.camera.radius, eye = add(c, dir, distance);
      const view = [right[0], up[0], dir[0], 0, right[1], up[1], dir[1], 0, right[2], up[2], dir[2], 0,
        -dot(right, eye), -dot(up, eye), -dot(dir, eye), 1];
      const m = Math.min(W, H);
      let proj;
      if (C.projection === "perspective") {
        const f = 1 / Math.tan(C.fov * Math.PI / 360), n = Math.max(distance - 1.05 * R, 0.001 * distance), fa = distance + 1.05 * R;
        proj = [f * m / W, 0, 0, 0, 0, f * m / H, 0, 0, 0, 0, (fa + n) / (n - fa), -1, 0, 0, 2 * fa * n / (n - fa), 0];
      } else {
        const n = distance - 1.05 * R, fa = distance + 1.05 * R;
        proj = [m / (W * halfExtent), 0, 0, 0, 0, m / (H * halfExtent), 0, 0, 0, 0, -2 / (fa - n), 0, 0, 0, -(fa + n) / (fa - n), 1];
      }
      return { view, projection: proj, eye, direction: dir };
    }

    function uniforms(p, values) {
      for (const [name, v] of Object.entries(values)) {
        const loc = gl.getUniformLocation(p, name);
        if (loc === null) continue;
        if (Array.isArray(v) && v.length === 16) gl.uniformMatrix4fv(loc, false, v);
        else if (Array.isArray(v)) gl["uniform" + v.length + "fv"](loc, v);
        else if (typeof v === "object") gl.uniform1i(loc, v.i);
        else gl.uniform1f(loc, v);
      }
    }
    const int = (i) => ({ i: i | 0 });
    function bind(p, unit, name, tex) {
      gl.activeTexture(gl.TEXTURE0 + unit);
      gl.bindTexture(gl.TEXTURE_2D, tex);
      const loc = gl.getUniformLocation(p, name);
      if (loc !== null) gl.uniform1i(loc, unit);
    }

    function draw() {
      const cam = matrices();
      const ramp = C.ramps[state.ramp];
      gl.viewport(0, 0, W, H);
      gl.bindFramebuffer(gl.FRAMEBUFFER, gbuffer);
      gl.clearBufferfv(gl.COLOR, 0, [0, 0, 0, 0]);
      gl.clearBufferfv(gl.COLOR, 1, [0, 0, 0, 0]);
      gl.clearBufferfv(gl.COLOR, 2, [0, 0, 0, 0]);
      gl.clearBufferiv(gl.COLOR, 3, [0, 0, 0, 0]);
      gl.clearBufferfv(gl.DEPTH, 0, [1]);
      gl.enable(gl.DEPTH_TEST);
      gl.useProgram(mesh);
      // Units as toonbake.live.TEXTURE_UNITS; absent ones get a 1x1 white texture.
      bind(mesh, 0, "u_normal_map", tex.u_normal_map);
      bind(mesh, 1, "u_stencil", tex.u_stencil || dummy);
      bind(mesh, 2, "u_ramp", tex["ramp" + state.ramp]);
      bind(mesh, 3, "u_albedo", tex.u_albedo || dummy);
      bind(mesh, 4, "u_occlusion", tex.u_occlusion || dummy);
      for (const [name, [kind, value]] of Object.entries(C.uniforms)) {
        const loc = gl.getUniformLocation(mesh, name);
        if (loc !== null) gl["uniform" + kind](loc, ...(kind.endsWith("v") ? [value] : Array.isArray(value) ? value : [value]));
      }
      const lights = C.uniforms.u_lights[1].slice();
      lights.splice(0, 3, ...normalize(state.light));
      uniforms(mesh, {
        u_view_matrix: cam.view, u_projection_matrix: cam.projection, u_has_map: int(C.map ? 1 : 0),
        u_shade_size: int(ramp.size), u_ndl: int(ramp.ndl), u_edges: int(state.edges && C.has_edge_ramp ? 1 : 0),
        u_perspective: int(C.projection === "perspective" ? 1 : 0), u_eye: cam.eye, u_view: cam.direction,
      });
      gl.uniform3fv(gl.getUniformLocation(mesh, "u_lights"), lights);
      gl.bindVertexArray(vao);
      gl.drawArrays(gl.TRIANGLES, 0, count);
      gl.disable(gl.DEPTH_TEST);
      if (state.creases) {
        gl.bindFramebuffer(gl.FRAMEBUFFER, creaseTarget);
        gl.clearBufferfv(gl.COLOR, 0, [0, 0, 0, 0]);
        gl.useProgram(crease);
        bind(crease, 0, "u_position", gPosition);
        bind(crease, 1, "u_face", gFace);
        bind(crease, 2, "u_face_normals", faceNormals);
        uniforms(crease, {
          u_view_matrix: cam.view, u_projection_matrix: cam.projection, u_size: [W, H], u_reach: C.lines.width / 2 + 0.5,
          u_face_width: int(C.face_width), u_perspective: int(C.projection === "perspective" ? 1 : 0), u_eye: cam.eye, u_direction: cam.direction,
          u_slack: C.creases.slack,
        });
        // Overlapping quads keep the larger coverage, as preview's max.
        gl.enable(gl.BLEND);
        gl.blendEquation(gl.MAX);
        gl.bindVertexArray(creaseVao);
        gl.drawArraysInstanced(gl.TRIANGLE_STRIP, 0, 4, C.creases.count);
        gl.disable(gl.BLEND);
        gl.blendEquation(gl.FUNC_ADD);
      }
      gl.useProgram(outline);
      gl.bindVertexArray(quad);
      bind(outline, 0, "u_colour", gColour);
      bind(outline, 1, "u_position", gPosition);
      bind(outline, 2, "u_normal", gNormal);
      bind(outline, 3, "u_face", gFace);
      bind(outline, 4, "u_face_normals", faceNormals);
      bind(outline, 5, "u_face_ids", faceIds);
      uniforms(outline, {
        u_face_width: int(C.face_width), u_perspective: int(C.projection === "perspective" ? 1 : 0), u_eye: cam.eye, u_direction: cam.direction,
        u_tolerance: C.lines.tolerance, u_threshold: C.lines.threshold, u_min_marks: int(C.lines.min_marks), u_width: C.lines.width,
        u_line_colour: C.lines.color, u_outline: int(state.outline ? 1 : 0), u_background: C.background ? C.background.concat([1]) : [0, 0, 0, 0],
        u_crease: int(state.creases ? 1 : 0),
      });
      bind(outline, 7, "u_creases", creaseCoverage);
      for (let stage = state.outline ? 0 : 3; stage <= 3; stage++) {
        gl.bindFramebuffer(gl.FRAMEBUFFER, stage < 3 ? stageTargets[stage] : null);
        if (stage > 0) bind(outline, 6, "u_previous", stages[stage - 1]);
        else bind(outline, 6, "u_previous", stages[2]);
        uniforms(outline, { u_stage: int(stage) });
        gl.drawArrays(gl.TRIANGLES, 0, 3);
      }
      const err = gl.getError();
      if (err !== gl.NO_ERROR) throw new Error("WebGL error " + err);
    }

    let pending = false;
    function redraw() {
      if (pending) return;
      pending = true;
      requestAnimationFrame(() => { pending = false; try { draw(); } catch (e) { fail(e); } });
    }

    // Controls.
    const $ = (id) => document.getElementById(id);
    const lightAngles = () => angles(state.light);
    function syncSliders() {
      const [az, el] = lightAngles();
      $("light-az").value = az.toFixed(1);
      $("light-el").value = el.toFixed(1);
      $("light-az-value").textContent = az.toFixed(0) + "\u00b0";
      $("light-el-value").textContent = el.toFixed(0) + "\u00b0";
    }
    function setLight(az, el) { state.light = direction(az, el); syncSliders(); redraw(); }
    $("light-az").addEventListener("input", () => setLight(+$("light-az").value, lightAngles()[1]));
    $("light-el").addEventListener("input", () => setLight(lightAngles()[0], +$("light-el").value));
    const picker = $("ramp");
    C.ramps.forEach((r, i) => { const o = document.createElement("option"); o.value = i; o.textContent = r.name; picker.appendChild(o); });
    picker.addEventListener("change", () => { state.ramp = +picker.value; redraw(); });
    $("edges").checked = state.edges;
    $("edges").disabled = !C.has_edge_ramp;
    $("edges").addEventListener("change", () => { state.edges = $("edges").checked; redraw(); });
    $("outlines").checked = state.outline;
    $("outlines").addEventListener("change", () => { state.outline = $("outlines").checked; redraw(); });
    $("creases").checked = state.creases;
    $("creases").disabled = C.creases.count === 0;
    $("creases").addEventListener("change", () => { state.creases = $("creases").checked; redraw(); });
    let drag = null;
    canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, light: e.shiftKey }; canvas.setPointerCapture(e.pointerId); });
    canvas.addEventListener("pointerup", () => { drag = null; });
    canvas.addEventListener("pointermove", (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX; drag.y = e.clientY;
      if (drag.light || e.shiftKey) {
        const [az, el] = lightAngles();
        setLight(((az + 0.5 * dx) % 360 + 360) % 360, Math.max(-90, Math.min(90, el - 0.5 * dy)));
      } else {
        state.az = ((state.az - 0.4 * dx) % 360 + 360) % 360;
        state.el = Math.max(-89.9, Math.min(89.9, state.el + 0.4 * dy));
        state.moved = true;
        redraw();
      }
    });
    canvas.addEventListener("wheel", (e) => {
      e.preventDefault();
      state.zoom = Math.max(0.05, Math.min(20, state.zoom * Math.exp(0.001 * e.deltaY)));
      state.moved = true;
      redraw();
    }, { passive: false });
    window.__toonbake = { state, redraw, setLight };
    syncSliders();
    draw();
    gl.finish();
    document.documentElement.dataset.ready = "1";
  }
})();
