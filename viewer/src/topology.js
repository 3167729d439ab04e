// Quad-mesh topology the view needs: unique edges and irregular vertices by valence (same rule as core.quadmesh).

/** Unique undirected edges of a quad list, with how many quads use each. */
export function quadEdges(quads) {
  const count = new Map();
  for (let q = 0; q < quads.length; q += 4) {
    for (let k = 0; k < 4; k++) {
      const a = quads[q + k];
      const b = quads[q + ((k + 1) % 4)];
      const key = a < b ? a * 0x100000000 + b : b * 0x100000000 + a;
      count.set(key, (count.get(key) || 0) + 1);
    }
  }
  const edges = new Uint32Array(count.size * 2);
  const uses = new Int32Array(count.size);
  let i = 0;
  for (const [key, n] of count) {
    edges[2 * i] = Math.floor(key / 0x100000000);
    edges[2 * i + 1] = key % 0x100000000;
    uses[i++] = n;
  }
  return { edges, uses };
}

/**
 * Irregular vertices: interior ones with valence != 4, boundary ones with valence not 2 or 3.
 * Returns a Map valence -> array of vertex ids.
 */
export function irregularVertices(quads, numVertices) {
  const { edges, uses } = quadEdges(quads);
  const valence = new Int32Array(numVertices);
  const boundary = new Uint8Array(numVertices);
  const used = new Uint8Array(numVertices);
  for (let e = 0; e < uses.length; e++) {
    const a = edges[2 * e];
    const b = edges[2 * e + 1];
    valence[a]++;
    valence[b]++;
    if (uses[e] === 1) boundary[a] = boundary[b] = 1;
  }
  for (const v of quads) used[v] = 1;
  const byValence = new Map();
  for (let v = 0; v < numVertices; v++) {
    if (!used[v]) continue;
    const k = valence[v];
    const irregular = boundary[v] ? k !== 2 && k !== 3 : k !== 4;
    if (!irregular) continue;
    if (!byValence.has(k)) byValence.set(k, []);
    byValence.get(k).push(v);
  }
  return byValence;
}
