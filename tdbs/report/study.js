// tdbs report: a study page. Its plots, and a click on a curve, a point or a table row
// opens that case's page (TDBS_DATA.targets, relative to this page).
"use strict";
(function () {
  var DATA = TDBS_DATA;
  var report = window.tdbsReport = {ready: false, errors: []};

  // A case's page, figures or folder; with none kept, its figures and the command that
  // makes its run, shown above the table.
  function open(index) {
    if (typeof index !== "number") { return; }
    if (DATA.targets[index]) {
      tdbsOpen(DATA.targets[index]);
      return;
    }
    var info = DATA.info[index], box = document.getElementById("case-info");
    if (!info) { return; }
    document.getElementById("case-name").textContent = info.name;
    document.getElementById("case-figures").textContent = info.figures;
    document.getElementById("case-command").textContent = info.command || "";
    document.getElementById("case-command-line").hidden = !info.command;
    box.hidden = false;
    box.scrollIntoView({block: "nearest"});
  }

  function draw() {
    var box = document.getElementById("plots");
    return Promise.all(DATA.plots.map(function (plot) {
      var div = document.createElement("div");
      div.className = "plot";
      div.id = "plot-" + plot.id;
      box.appendChild(div);
      var layout = tdbsLayout(Object.assign({title: {text: plot.title, font: {size: 12}},
                                             height: 340}, plot.layout));
      return Plotly.newPlot(div, plot.traces, layout, TDBS_PLOT_CONFIG).then(function () {
        div.on("plotly_click", function (ev) {
          var pt = ev.points && ev.points[0];
          if (pt) { open(pt.customdata); }
        });
      });
    }));
  }

  function start() {
    Array.prototype.forEach.call(document.querySelectorAll("tr[data-case]"), function (tr) {
      tr.addEventListener("click", function () { open(Number(tr.dataset.case)); });
    });
    return draw().then(function () { report.ready = true; });
  }

  tdbsStart(report, start);
})();
