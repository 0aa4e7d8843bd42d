// spatialnav report: sorting and filtering of the episode table. Plain script, no network.
// Reads the rows' keys from <script type="application/json" id="episodes-data"> with JSON.parse;
// it only reorders and hides the rows the page already has (never builds HTML from data), so
// with scripts off the page is the same table, unsorted and unfiltered.
"use strict";
(function () {
  const source = document.getElementById("episodes-data");
  const table = document.getElementById("episodes");
  if (!source || !table) return;
  const data = JSON.parse(source.textContent);
  const body = table.tBodies[0];
  const rows = Array.from(body.rows);
  const controls = document.getElementById("controls");
  const success = document.getElementById("filter-success");
  const scan = document.getElementById("filter-scan");
  const text = document.getElementById("filter-text");
  const count = document.getElementById("count");
  controls.hidden = false;
  controls.addEventListener("submit", (event) => event.preventDefault());

  function filter() {
    const wanted = success.value;
    const inScan = scan.value;
    const words = text.value.toLowerCase().split(/\s+/).filter((w) => w.length > 0);
    let shown = 0;
    for (const row of rows) {
      const d = data[Number(row.dataset.row)];
      const keep =
        (wanted === "all" || (wanted === "yes") === d.success) &&
        (inScan === "" || d.scan === inScan) &&
        words.every((w) => d.text.includes(w));
      row.hidden = !keep;
      if (keep) shown += 1;
    }
    count.textContent = shown + " of " + data.length + " episodes";
  }

  function compare(a, b) {
    // Missing values sort last whichever the direction.
    if (a === null || a === undefined) return b === null || b === undefined ? 0 : 1;
    if (b === null || b === undefined) return -1;
    if (typeof a === "number" && typeof b === "number") return a - b;
    return String(a).localeCompare(String(b), undefined, { numeric: true });
  }

  const headers = Array.from(table.tHead.rows[0].cells).filter((th) => th.dataset.key !== undefined);
  function sortBy(th) {
    const key = Number(th.dataset.key);
    const descending = th.getAttribute("aria-sort") === "ascending";
    for (const other of headers) other.removeAttribute("aria-sort");
    th.setAttribute("aria-sort", descending ? "descending" : "ascending");
    const sign = descending ? -1 : 1;
    const sorted = rows.slice().sort((x, y) => {
      const a = data[Number(x.dataset.row)].keys[key];
      const b = data[Number(y.dataset.row)].keys[key];
      const nullA = a === null || a === undefined;
      const nullB = b === null || b === undefined;
      if (nullA || nullB) return compare(a, b);
      return sign * compare(a, b) || Number(x.dataset.row) - Number(y.dataset.row);
    });
    for (const row of sorted) body.appendChild(row);
  }
  for (const th of headers) {
    th.tabIndex = 0;
    th.title = "sort by this column";
    th.addEventListener("click", () => sortBy(th));
    th.addEventListener("keydown", (event) => {
      if (event.key === "Enter" || event.key === " ") {
        event.preventDefault();
        sortBy(th);
      }
    });
  }
  for (const input of [success, scan]) input.addEventListener("change", filter);
  text.addEventListener("input", filter);
  filter();
})();
