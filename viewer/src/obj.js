// Minimal OBJ reader for what the service writes: `v x y z` and `f a b c [d]` lines (1-based, optional /vt/vn).

/** Returns {positions: Float32Array (n*3), faces: Uint32Array (m*k), arity: k} for a mesh whose faces all have k corners. */
export function parseObj(text, arity) {
  const positions = [];
  const faces = [];
  const lines = text.split("\n");
  for (const line of lines) {
    if (line.startsWith("v ")) {
      const p = line.trim().split(/\s+/);
      positions.push(+p[1], +p[2], +p[3]);
    } else if (line.startsWith("f ")) {
      const p = line.trim().split(/\s+/).slice(1);
      if (p.length !== arity) throw new Error(`expected faces with ${arity} corners, got ${p.length}`);
      const n = positions.length / 3;
      for (const token of p) {
        const i = parseInt(token, 10);
        faces.push(i > 0 ? i - 1 : n + i);
      }
    }
  }
  return { positions: new Float32Array(positions), faces: new Uint32Array(faces), arity };
}
