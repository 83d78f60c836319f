// tdbs report: what the run page and the study pages share (plotly settings, links).
"use strict";
var TDBS_PLOT_CONFIG = {
  displaylogo: false, showSendToCloud: false, showLink: false, responsive: true,
  scrollZoom: false, modeBarButtonsToRemove: ["sendDataToCloud", "lasso2d", "select2d"]
};

function tdbsLayout(extra) {
  var layout = {
    margin: {l: 64, r: 12, t: 30, b: 64}, height: 280, font: {size: 11},
    legend: {orientation: "h", y: -0.32, font: {size: 10}},
    xaxis: {title: {text: "time [s]"}, zeroline: false},
    yaxis: {zeroline: false},
    hovermode: "closest", paper_bgcolor: "#fff", plot_bgcolor: "#fafafa"
  };
  extra = extra || {};
  Object.keys(extra).forEach(function (k) {
    if (layout[k] && typeof extra[k] === "object" && !Array.isArray(extra[k])) {
      layout[k] = Object.assign({}, layout[k], extra[k]);
    } else {
      layout[k] = extra[k];
    }
  });
  return layout;
}

// Opens a page of the study's folder (a case's run page, or its figures), given relative to
// this page: the study page keeps such targets in its data, not in href attributes.
function tdbsOpen(target) {
  if (target) { window.location.href = target; }
}

// Runs start() once the document is parsed; an error of its Promise is kept in
// report.errors and logged.
function tdbsStart(report, start) {
  function run() {
    Promise.resolve().then(start).catch(function (e) {
      report.errors.push(String(e));
      console.error("tdbs report:", e);
    });
  }
  if (document.readyState === "loading") {
    document.addEventListener("DOMContentLoaded", run);
  } else {
    run();
  }
}
