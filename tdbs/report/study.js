// tdbs report: a study page. Its plots, and a click on a curve, a point or a table row
// opens that case's page (TDBS_DATA.targets, relative to this page).
"use strict";
(function () {
  var DATA = TDBS_DATA;
  var report = window.tdbsReport = {ready: false, errors: []};

  function open(index) {
    if (typeof index === "number" && DATA.targets[index]) { tdbsOpen(DATA.targets[index]); }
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
