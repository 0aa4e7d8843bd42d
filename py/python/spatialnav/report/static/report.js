// spatialnav report: sorting and filtering of the episode table. Plain script, no network.
// Reads the rows' keys from <script type="application/json" id="episodes-data"> with JSON.parse;
// it only reorders and hides the rows the page already has (never builds HTML from data), so
// with scripts off the page is the same table, unsorted and unfiltered. The view is kept in the
// address's fragment (#sort=SR&order=desc&success=no&scan=…&q=…), so a sorted, filtered view
// can be bookmarked or sent as a link.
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
  function sortBy(th, descending) {
    const key = Number(th.dataset.key);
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

  // The view in the fragment: read once at load, written on every change.
  function saveView() {
    const view = new URLSearchParams();
    const sorted = headers.find((th) => th.hasAttribute("aria-sort"));
    if (sorted) {
      view.set("sort", sorted.dataset.name);
      view.set("order", sorted.getAttribute("aria-sort") === "descending" ? "desc" : "asc");
    }
    if (success.value !== "all") view.set("success", success.value);
    if (scan.value !== "") view.set("scan", scan.value);
    if (text.value !== "") view.set("q", text.value);
    const fragment = view.toString();
    history.replaceState(null, "", fragment ? "#" + fragment : location.pathname + location.search);
  }
  function loadView() {
    const view = new URLSearchParams(location.hash.slice(1));
    const pick = (select, value) => {
      if (value !== null && Array.from(select.options).some((o) => o.value === value)) select.value = value;
    };
    pick(success, view.get("success"));
    pick(scan, view.get("scan"));
    if (view.get("q") !== null) text.value = view.get("q");
    const th = headers.find((h) => h.dataset.name === view.get("sort"));
    if (th) sortBy(th, view.get("order") === "desc");
  }
  for (const th of headers) {
    th.tabIndex = 0;
    th.title = "sort by this column";
    // A second click on the sorted column reverses it.
    const toggle = () => {
      sortBy(th, th.getAttribute("aria-sort") === "ascending");
      saveView();
    };
    th.addEventListener("click", toggle);
    th.addEventListener("keydown", (event) => {
      if (event.key === "Enter" || event.key === " ") {
        event.preventDefault();
        toggle();
      }
    });
  }
  const refilter = () => {
    filter();
    saveView();
  };
  for (const input of [success, scan]) input.addEventListener("change", refilter);
  text.addEventListener("input", refilter);
  loadView();
  filter();
})();
