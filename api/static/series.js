// The run's generation rows as chart columns, appended to as `?since=N` brings new ones.

/** Column name -> how to read it from a /runs/{id}/generations item. */
const COLUMNS = {
  generation: (g) => g.generation,
  best_f: (g) => g.best_f,
  mean_f: (g) => g.mean_f,
  worst_f: (g) => g.worst_f,
  best_s: (g) => g.best_s,
  mean_s: (g) => g.mean_s,
  worst_s: (g) => g.worst_s,
  mean_s_linked: (g) => g.mean_s_linked ?? null,
  worst_s_linked: (g) => g.worst_s_linked ?? null,
  orphans_s: (g) => g.orphans_s ?? g.stats.s_orphans ?? null,
  size_mean: (g) => g.tree_size_mean,
  size_max: (g) => g.stats.size_max ?? null,
  evaluations: (g) => g.evaluations,
  cache_hits: (g) => g.cache_hits,
  linked: (g) => g.stats.s_linked ?? null,
  orphans: (g) => g.stats.s_orphans ?? null,
  seconds: (g) => g.seconds,
};

export class GenerationSeries {
  constructor() {
    this.columns = Object.fromEntries(Object.keys(COLUMNS).map((k) => [k, []]));
    this.last = null;  // the newest generation held: the next poll asks ?since=last
  }

  get length() {
    return this.columns.generation.length;
  }

  /** Append items (ascending, numbered above `last`); returns how many were new. */
  add(items) {
    let added = 0;
    for (const item of items) {
      if (this.last !== null && item.generation <= this.last) continue;
      for (const [name, read] of Object.entries(COLUMNS)) this.columns[name].push(read(item) ?? null);
      this.last = item.generation;
      added += 1;
    }
    return added;
  }

  /** uPlot's aligned data: [generations, ...the named columns]. */
  data(...names) {
    return [this.columns.generation, ...names.map((n) => this.columns[n])];
  }
}
