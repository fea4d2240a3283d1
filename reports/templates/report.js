// The design report's one script (reports/interactive.py puts its SHA-256 in the page's
// Content-Security-Policy). Tables of class "sortable" sort by a click on a heading (again:
// the other way); each div.explore draws its map's grid from a JSON data block and reads out
// the delays, the unstable-root count and Re s_dom of the cell under the pointer. No library,
// no request; the print style hides what this script adds.
(function () {
  "use strict";

  // A cell's text as a number: "0.1234", "-1e-05", "(0.1, 0.2)" (its first entry); else NaN.
  function numberOf(text) {
    var t = text.trim().replace(/^[(\[]/, "").replace(/\u2212/g, "-");
    if (!/^[-+]?(\d|\.\d)/.test(t) && !/^[-+]?inf/.test(t)) {
      return NaN;
    }
    if (/^[-+]?inf/.test(t)) {
      return t.charAt(0) === "-" ? -Infinity : Infinity;
    }
    return parseFloat(t);
  }

  function missing(text) {
    var t = text.trim();
    return t === "" || t === "\u2014";
  }

  function sortBy(table, th, col) {
    var body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    var up = th.getAttribute("aria-sort") !== "ascending";
    var texts = rows.map(function (r) {
      return r.cells[col] ? r.cells[col].textContent : "";
    });
    var numeric = texts.every(function (t) {
      return missing(t) || !isNaN(numberOf(t));
    });
    var order = rows.map(function (r, k) {
      return k;
    });
    order.sort(function (a, b) {
      var ta = texts[a], tb = texts[b];
      if (missing(ta) || missing(tb)) {
        return missing(ta) === missing(tb) ? a - b : missing(ta) ? 1 : -1; // missing last
      }
      var c = numeric ? numberOf(ta) - numberOf(tb) : ta.localeCompare(tb);
      return (up ? c : -c) || a - b;
    });
    order.forEach(function (k) {
      body.appendChild(rows[k]);
    });
    Array.prototype.forEach.call(th.parentNode.cells, function (h) {
      h.removeAttribute("aria-sort");
    });
    th.setAttribute("aria-sort", up ? "ascending" : "descending");
  }

  function sortable(table) {
    if (!table.tHead || !table.tBodies.length) {
      return;
    }
    var heads = table.tHead.rows[table.tHead.rows.length - 1].cells;
    Array.prototype.forEach.call(heads, function (th, col) {
      th.tabIndex = 0;
      th.title = "sort by this column";
      th.addEventListener("click", function () {
        sortBy(table, th, col);
      });
      th.addEventListener("keydown", function (ev) {
        if (ev.key === "Enter" || ev.key === " ") {
          ev.preventDefault();
          sortBy(table, th, col);
        }
      });
    });
  }

  function fmt(x) {
    if (x === null || x === undefined) {
      return "\u2014";
    }
    return String(Number(x.toPrecision(4)));
  }

  // Stable cells: blue, darker for a more negative Re s_dom; unstable: orange, darker for more
  // unstable roots; on a boundary: dark grey; no value: white.
  function colour(d, i, j, lo, hi) {
    var n = d.unstable[i][j], re = d.real[i][j];
    if (d.boundary[i][j]) {
      return "#555";
    }
    if (n === null) {
      return "#fff";
    }
    if (n > 0) {
      var k = Math.min(n, 6) / 6;
      return "rgb(" + Math.round(250 - 40 * k) + "," + Math.round(205 - 110 * k) + ",120)";
    }
    if (re === null || hi <= lo) {
      return "rgb(150,185,230)";
    }
    var t = (re - lo) / (hi - lo); // 0: most negative
    return "rgb(" + Math.round(40 + 170 * t) + "," + Math.round(80 + 140 * t) + ",230)";
  }

  function explorer(box) {
    var source = document.getElementById(box.getAttribute("data-grid"));
    var canvas = box.querySelector("canvas");
    var out = box.querySelector("output");
    if (!source || !canvas || !out || !canvas.getContext) {
      return;
    }
    var d = JSON.parse(source.textContent);
    var n1 = d.tau1.length, n2 = d.delays === 2 ? d.tau2.length : 1;
    var lo = Infinity, hi = -Infinity;
    for (var i = 0; i < n1; i++) {
      for (var j = 0; j < n2; j++) {
        if (d.unstable[i][j] === 0 && d.real[i][j] !== null) {
          lo = Math.min(lo, d.real[i][j]);
          hi = Math.max(hi, d.real[i][j]);
        }
      }
    }
    var idle = out.textContent;
    var ctx = canvas.getContext("2d");
    function draw(hot) {
      var w = canvas.width / n1, h = canvas.height / n2;
      for (var i = 0; i < n1; i++) {
        for (var j = 0; j < n2; j++) {
          ctx.fillStyle = colour(d, i, j, lo, hi);
          ctx.fillRect(i * w, (n2 - 1 - j) * h, Math.ceil(w), Math.ceil(h));
        }
      }
      if (hot) {
        ctx.strokeStyle = "#000";
        ctx.lineWidth = 2;
        ctx.strokeRect(hot[0] * w + 1, (n2 - 1 - hot[1]) * h + 1, w - 2, h - 2);
      }
    }
    function cellAt(ev) {
      var r = canvas.getBoundingClientRect();
      var i = Math.floor(((ev.clientX - r.left) / r.width) * n1);
      var j = n2 - 1 - Math.floor(((ev.clientY - r.top) / r.height) * n2);
      return [Math.max(0, Math.min(n1 - 1, i)), Math.max(0, Math.min(n2 - 1, j))];
    }
    function show(c) {
      var i = c[0], j = c[1], n = d.unstable[i][j];
      var where = d.names[0] + " = " + fmt(d.tau1[i]) + " " + d.time;
      if (d.delays === 2) {
        where += ", " + d.names[1] + " = " + fmt(d.tau2[j]) + " " + d.time;
      }
      out.textContent =
        where + ": " + (n === null ? "undecided" : n) + " unstable root" + (n === 1 ? "" : "s") +
        ", Re s_dom = " + fmt(d.real[i][j]) + " " + d.rate +
        (d.boundary[i][j] ? " (on a stability boundary)" : "");
      out.setAttribute("data-cell", i + "," + j);
      draw(c);
    }
    canvas.addEventListener("mousemove", function (ev) {
      show(cellAt(ev));
    });
    canvas.addEventListener("mouseleave", function () {
      out.textContent = idle;
      out.removeAttribute("data-cell");
      draw(null);
    });
    draw(null);
    box.classList.add("ready");
  }

  Array.prototype.forEach.call(document.querySelectorAll("table.sortable"), sortable);
  Array.prototype.forEach.call(document.querySelectorAll("div.explore"), explorer);
})();
