// ood-bench report: the episode browser (filters, and the record / video of the episode clicked).
// Plain JavaScript, no library: the page works from file:// with no network.
(() => {
  "use strict";
  const data = JSON.parse(document.getElementById("episode-data").textContent);
  const tiles = Array.from(document.querySelectorAll("#episode-grid .tile"));
  const selects = Array.from(document.querySelectorAll("#episode-filters select"));
  const count = document.getElementById("episode-count");
  const dialog = document.getElementById("episode-dialog");
  let current = -1;

  function applyFilters() {
    let shown = 0;
    const perOutcome = {};
    for (const tile of tiles) {
      const ok = selects.every((s) => !s.value || tile.dataset[s.name] === s.value);
      tile.hidden = !ok;
      if (ok) {
        shown += 1;
        perOutcome[tile.dataset.outcome] = (perOutcome[tile.dataset.outcome] || 0) + 1;
      }
    }
    count.textContent = `${shown} of ${tiles.length} episodes`;
    for (const el of document.querySelectorAll("[data-outcome-count]")) {
      el.textContent = perOutcome[el.dataset.outcomeCount] || 0;
    }
  }

  function text(value) {
    if (value === null || value === undefined) return "";
    if (typeof value === "object") return JSON.stringify(value);
    return String(value);
  }

  function show(index) {
    const episode = data.episodes[index];
    const record = episode.record;
    current = index;
    document.getElementById("episode-title").textContent =
      `${record.episode_id} — ${data.outcomes[episode.outcome]} — ${data.names[record.policy] || record.policy}`;
    const media = document.getElementById("episode-media");
    media.replaceChildren();
    media.className = `outcome-${episode.outcome}`;
    if (episode.video) {
      const video = document.createElement("video");
      video.src = episode.video;
      video.controls = true;
      video.preload = "metadata";
      if (episode.frame) video.poster = episode.frame;
      media.append(video);
    } else if (episode.frame) {
      const img = document.createElement("img");
      img.src = episode.frame;
      img.alt = `first frame of ${record.episode_id}`;
      media.append(img);
      const note = document.createElement("p");
      note.className = "caption";
      note.textContent = "First frame (this run kept no video; run with --video for one).";
      media.append(note);
    }
    const table = document.getElementById("episode-record");
    table.replaceChildren();
    const rows = Object.entries(record);
    if (record.run_id !== episode.run) rows.unshift(["run folder", episode.run]);
    for (const [key, value] of rows) {
      const tr = table.insertRow();
      const th = document.createElement("th");
      th.textContent = key;
      tr.append(th);
      tr.insertCell().textContent = text(value);
    }
    if (!dialog.open) dialog.showModal();
  }

  function step(delta) {
    const shown = tiles.filter((t) => !t.hidden).map((t) => Number(t.dataset.index));
    if (!shown.length) return;
    const at = shown.indexOf(current);
    const next = at < 0 ? 0 : (at + delta + shown.length) % shown.length;
    show(shown[next]);
  }

  for (const select of selects) select.addEventListener("change", applyFilters);
  document.getElementById("episode-filters").addEventListener("submit", (e) => e.preventDefault());
  for (const tile of tiles) tile.addEventListener("click", () => show(Number(tile.dataset.index)));
  for (const button of dialog.querySelectorAll("[data-step]")) {
    button.addEventListener("click", () => step(Number(button.dataset.step)));
  }
  dialog.addEventListener("keydown", (e) => {
    if (e.key === "ArrowRight") step(1);
    if (e.key === "ArrowLeft") step(-1);
  });
  dialog.addEventListener("close", () => {
    for (const video of dialog.querySelectorAll("video")) video.pause();
  });
  applyFilters();
  document.body.dataset.ready = "true";
})();
