/* rampgis web map: ramps by status, popups with the CEM-5773ADE values, filters, visits.
 *
 * Reads three JSON blocks of the page (#rampgis-config, #rampgis-data and, only when a
 * popup or an overlay first needs a figure, #rampgis-figures) and draws them with
 * Leaflet. Nothing is fetched: no base map unless config.basemap is "osm".
 *
 * window.rampgisMap is a small API for tests and the curious:
 *   ready, readyMs            true once drawn; ms from navigation start to then
 *   count()                   ramp shapes on the map now (outlines or, zoomed out, dots)
 *   total()                   ramps in the file
 *   visibleIds()              ramp_ids passing the filters
 *   openPopup(id)             fire the ramp's click handler (opens its popup); false if hidden
 *   popupText()               text of the open popup ('' when none)
 *   setStatus(status, on), setFeature(letter | '' | '*' | '-')
 *   routeCount(), visitCount(), days()
 */
(function () {
  'use strict';

  var $ = function (id) { return document.getElementById(id); };
  var parse = function (id) { return JSON.parse($(id).textContent); };
  var config = parse('rampgis-config');
  var data = parse('rampgis-data');
  var figures = null;

  var OUTLINE_ZOOM = 18;   // from this zoom on ramps are outlines, below it dots
  var FIGURE_ZOOM = 19;    // figures drawn on the map from this zoom on
  var CANVAS_ABOVE = 3000; // draw on a canvas instead of SVG for more ramps than this

  function figure(id) {
    if (figures === null) { figures = parse('rampgis-figures'); }
    return figures[id] || null;
  }

  function esc(s) {
    return String(s === null || s === undefined ? '' : s).replace(/[&<>"']/g, function (c) {
      return { '&': '&amp;', '<': '&lt;', '>': '&gt;', '"': '&quot;', "'": '&#39;' }[c];
    });
  }

  function fmt(v, digits) {
    return (v === null || v === undefined) ? '\u2014' : Number(v).toFixed(digits);
  }

  var statusInfo = {};
  data.statuses.forEach(function (s) { statusInfo[s.status] = s; });
  var colourOf = function (st) { return (statusInfo[st] || { colour: '#969696' }).colour; };
  var labelOf = function (st) { return (statusInfo[st] || { label: st }).label; };

  // ------------------------------------------------------------------ the map
  var many = data.ramps.features.length > CANVAS_ABOVE;
  var map = L.map('map', { maxZoom: 22, zoomSnap: 0.25, preferCanvas: many });
  map.attributionControl.setPrefix('rampgis \u00b7 Leaflet ' + esc(config.leaflet));
  var basemap = null;
  if (config.basemap === 'osm') {
    basemap = L.tileLayer(config.osm.url, {
      maxNativeZoom: 19, maxZoom: 22, attribution: config.osm.attribution
    }).addTo(map);
  }
  L.control.scale({ metric: true, imperial: true, maxWidth: 150 }).addTo(map);
  map.createPane('figures').style.zIndex = 350;

  var tiles = L.geoJSON(data.tiles, {
    style: function (f) {
      var failed = f.properties.status === 'failed';
      return { color: failed ? '#e31a1c' : '#777', weight: 1.5, dashArray: '6 4',
               fillColor: '#ffffff', fillOpacity: 0.45, className: 'rg-tile' };
    },
    onEachFeature: function (f, layer) {
      var p = f.properties;
      layer.bindTooltip(esc(p.source) + ' (' + esc(p.status) + ')' +
                        (p.error ? ': ' + esc(p.error) : ''), { sticky: true });
    }
  }).addTo(map);

  // ------------------------------------------------------------------ popups
  function limitText(rule) {
    if (!rule) { return '\u2014'; }
    return (rule.kind === 'max' ? '\u2264 ' : '\u2265 ') + rule.limit + ' ' + rule.unit;
  }

  function beyond(v, rule) {
    if (v === null || !rule) { return false; }
    return rule.kind === 'max' ? Math.abs(v) > rule.limit : v < rule.limit;
  }

  function valuesTable(p) {
    var rs = data.rules[p.rules] || {};
    var rows = ['<tr><th>field</th><th>value</th><th>SE</th><th>limit</th><th>feature</th></tr>'];
    data.features.forEach(function (feat, fi) {
      var rule = rs.features ? rs.features[feat.letter] : null;
      var pass = p.pass[fi];
      var cls = pass === 1 ? 'pass' : (pass === 0 ? 'fail' : 'na');
      var word = pass === 1 ? 'pass' : (pass === 0 ? 'fail' : '\u2014');
      feat.subs.forEach(function (sub, k) {
        var i = data.subfeatures.indexOf(sub);
        var v = p.v[i], se = p.se[i];
        var unit = rule ? (rule.unit === '%' ? ' %' : ' in') : '';
        rows.push('<tr data-field="' + sub + '"><td class="f">' + sub + '</td>' +
          '<td class="' + (beyond(v, rule) ? 'beyond' : '') + '">' + fmt(v, 2) +
          (v === null ? '' : unit) + '</td><td>' + (se === null ? '' : '\u00b1' + fmt(se, 2)) +
          '</td><td>' + limitText(rule) + '</td>' +
          (k === 0 ? '<td rowspan="' + feat.subs.length + '" class="' + cls + '" title="' +
            esc(rule ? rule.description : feat.description) + '">' + feat.letter + ' ' +
            word + '</td>' : '') + '</tr>');
      });
    });
    return '<div class="scroll"><table>' + rows.join('') + '</table></div>';
  }

  function popupHtml(entry) {
    var p = entry.props;
    var rs = data.rules[p.rules] || {};
    var h = ['<div class="rg-popup" data-ramp-id="' + esc(p.id) + '">'];
    h.push('<h3>Ramp ' + esc(p.id) + '</h3><div class="cols"><div class="left">');
    h.push('<span class="status" style="background:' + colourOf(p.status) + '">' +
           esc(labelOf(p.status)) + '</span> ');
    h.push(p.failed.length ? 'failed: <b>' + esc(p.failed.join(', ')) + '</b>' : 'no failed feature');
    h.push('<div>QC: ' + (p.qc === false ? '<b>failed</b>' : (p.qc ? 'passed' : '\u2014')) +
           (p.density !== null ? ' \u00b7 ' + fmt(p.density, 0) + ' pts/m\u00b2' : '') + '</div>');
    if (p.reasons.length) {
      h.push('<ul class="reasons">' + p.reasons.map(function (r) {
        return '<li>' + esc(r) + '</li>';
      }).join('') + '</ul>');
    }
    if (p.fig) {
      var fig = figure(p.id);
      if (fig) {
        h.push('<img class="fig" alt="top-down figure of the points by component" ' +
               'src="data:image/png;base64,' + fig.png + '">');
        h.push('<div class="meta">' + data.components.map(function (c) {
          return '<span class="key"><span class="swatch" style="width:9px;height:9px;' +
                 'background:' + c.colour + '"></span> ' + esc(c.name) + '</span>';
        }).join(' ') + '</div>');
      }
    }
    h.push('<div class="meta">rules ' + esc(rs.title || p.rules) +
           (rs.error ? ' (limits unknown: ' + esc(rs.error) + ')' : '') +
           (rs.tolerance_pct !== undefined ? '; review margin ' + rs.tolerance_pct + ' %' : '') +
           '<br>' + fmt(p.lat, 6) + ', ' + fmt(p.lon, 6) + ' \u00b7 ' + esc(p.source) +
           (p.processed ? ' \u00b7 ' + esc(p.processed) : '') + '</div>');
    if (p.report) {
      h.push('<div><a class="report" href="' + esc(p.report) +
             '" target="_blank" rel="noopener">inspection record (PDF)</a></div>');
    }
    h.push('</div><div class="right">' + valuesTable(p) + '</div></div></div>');
    return h.join('');
  }

  // ------------------------------------------------------------------ ramps
  var renderer = many ? L.canvas({ padding: 0.5 }) : L.svg({ padding: 0.5 });
  var entries = [];
  var byId = {};
  var outlines = L.featureGroup();
  var dots = L.featureGroup();
  data.ramps.features.forEach(function (f) {
    if (!f.geometry) { return; }
    var p = f.properties;
    var cls = 'rg-ramp rg-status-' + p.status;
    var style = { color: '#222', weight: 1, fillColor: colourOf(p.status), fillOpacity: 0.55,
                  className: cls, renderer: renderer };
    var outline = L.GeoJSON.geometryToLayer(f, {
      pointToLayer: function (_f, ll) { return L.circleMarker(ll, { radius: 7 }); }
    });
    outline.setStyle(style);
    var centre = (p.lat !== null && p.lon !== null) ? L.latLng(p.lat, p.lon)
      : (outline.getBounds ? outline.getBounds().getCenter() : outline.getLatLng());
    var dot = L.circleMarker(centre, { radius: 6, color: '#222', weight: 1,
      fillColor: colourOf(p.status), fillOpacity: 0.9, className: cls, renderer: renderer });
    var entry = { props: p, outline: outline, dot: dot, centre: centre, visible: true,
                  failed: {}, overlay: null };
    p.failed.forEach(function (x) { entry.failed[x] = true; });
    var content = function () { return popupHtml(entry); };
    var opts = { maxWidth: 600, minWidth: 300, autoPanPadding: [20, 20] };
    outline.bindPopup(content, opts);
    dot.bindPopup(content, opts);
    outline.bindTooltip(esc(p.id) + ' \u00b7 ' + esc(labelOf(p.status)), { sticky: true });
    dot.bindTooltip(esc(p.id) + ' \u00b7 ' + esc(labelOf(p.status)));
    entries.push(entry);
    byId[p.id] = entry;
  });

  function shown() { return map.getZoom() >= OUTLINE_ZOOM ? outlines : dots; }

  function swapGroups() {
    var want = shown(), other = want === outlines ? dots : outlines;
    if (map.hasLayer(other)) { map.removeLayer(other); }
    if (!map.hasLayer(want)) { map.addLayer(want); }
  }

  // ------------------------------------------------------------------ figures on the map
  var figureLayer = L.layerGroup().addTo(map);
  var figuresOn = Boolean(data.meta.figures);

  function updateFigures() {
    if (!figuresOn || map.getZoom() < FIGURE_ZOOM) { figureLayer.clearLayers(); return; }
    var view = map.getBounds().pad(0.2);
    entries.forEach(function (e) {
      var want = e.visible && e.props.fig && view.contains(e.centre);
      if (want && !e.overlay) {
        var fig = figure(e.props.id);
        if (!fig) { return; }
        e.overlay = L.imageOverlay('data:image/png;base64,' + fig.png, fig.bounds,
          { pane: 'figures', opacity: 0.95, className: 'rg-figure' });
      }
      if (e.overlay) {
        if (want && !figureLayer.hasLayer(e.overlay)) { figureLayer.addLayer(e.overlay); }
        if (!want && figureLayer.hasLayer(e.overlay)) { figureLayer.removeLayer(e.overlay); }
      }
    });
  }

  // ------------------------------------------------------------------ filters
  var statusOn = {};
  data.statuses.forEach(function (s) { statusOn[s.status] = true; });
  var featureSel = '';

  function passes(e) {
    if (statusOn[e.props.status] === false) { return false; }
    if (featureSel === '') { return true; }
    if (featureSel === '*') { return e.props.failed.length > 0; }
    if (featureSel === '-') { return e.props.failed.length === 0; }
    return Boolean(e.failed[featureSel]);
  }

  function applyFilters() {
    var n = 0;
    entries.forEach(function (e) {
      var vis = passes(e);
      var drawn = outlines.hasLayer(e.outline);
      if (vis && !drawn) { outlines.addLayer(e.outline); dots.addLayer(e.dot); }
      if (!vis && drawn) {
        e.outline.closePopup(); e.dot.closePopup();
        outlines.removeLayer(e.outline); dots.removeLayer(e.dot);
      }
      e.visible = vis;
      if (vis) { n += 1; }
    });
    $('rg-summary').textContent = 'showing ' + n + ' of ' + entries.length + ' ramps';
    updateFigures();
  }

  // ------------------------------------------------------------------ visits by day
  var dayGroups = {};
  var routeLines = [];
  var visitDots = [];
  data.days.forEach(function (d) {
    dayGroups[d.day] = { info: d, group: L.featureGroup().addTo(map) };
  });
  data.routes.features.forEach(function (f) {
    var p = f.properties, g = dayGroups[p.day];
    var line = L.GeoJSON.geometryToLayer(f);
    line.setStyle({ color: g.info.colour, weight: 4, opacity: 0.85, className: 'rg-route' });
    line.bindPopup('<b>Day ' + p.day + '</b>: ' + fmt(p.n_ramps, 0) + ' ramps, ' +
                   fmt(p.length_m === null ? null : p.length_m / 1000, 1) + ' km, ' +
                   fmt(p.duration_min, 0) + ' min');
    g.group.addLayer(line);
    routeLines.push(line);
  });
  data.visits.features.forEach(function (f) {
    var p = f.properties, g = dayGroups[p.day];
    var ll = L.latLng(f.geometry.coordinates[1], f.geometry.coordinates[0]);
    var m = L.circleMarker(ll, { radius: 8, color: '#fff', weight: 1.5, fillColor: g.info.colour,
                                 fillOpacity: 1, className: 'rg-visit' });
    m.bindPopup('<b>Day ' + p.day + ', visit ' + fmt(p.order, 0) + '</b><br>ramp ' +
                esc(p.ramp_id) + '<br>check: ' + (esc(p.check) || '\u2014'));
    if (p.order !== null) {
      m.bindTooltip(String(p.order), { permanent: true, direction: 'center',
                                       className: 'rg-visit-label', interactive: false });
    }
    g.group.addLayer(m);
    visitDots.push(m);
  });

  // ------------------------------------------------------------------ the panel
  function checkbox(parent, label, checked, onChange, swatch, count) {
    var lab = document.createElement('label');
    var box = document.createElement('input');
    box.type = 'checkbox';
    box.checked = checked;
    box.addEventListener('change', function () { onChange(box.checked); });
    lab.appendChild(box);
    if (swatch) { lab.appendChild(swatch); }
    lab.appendChild(document.createTextNode(label));
    if (count !== undefined) {
      var c = document.createElement('span');
      c.className = 'count';
      c.textContent = count;
      lab.appendChild(c);
    }
    parent.appendChild(lab);
    return box;
  }

  function swatch(colour, kind) {
    var s = document.createElement('span');
    s.className = 'swatch' + (kind ? ' ' + kind : '');
    if (kind === 'line') { s.style.borderTopColor = colour; } else if (colour) {
      s.style.background = colour;
    }
    return s;
  }

  $('rg-title').textContent = 'Curb ramps: ' + data.meta.title;
  data.statuses.forEach(function (s) {
    var box = checkbox($('rg-status'), s.label, true, function (on) {
      statusOn[s.status] = on; applyFilters();
    }, swatch(s.colour), s.count);
    box.dataset.status = s.status;
  });

  var sel = $('rg-feature');
  var opt = function (value, text) {
    var o = document.createElement('option');
    o.value = value; o.textContent = text; sel.appendChild(o);
  };
  var nFailed = {};
  entries.forEach(function (e) {
    e.props.failed.forEach(function (x) { nFailed[x] = (nFailed[x] || 0) + 1; });
  });
  opt('', 'all ramps');
  opt('*', 'any failed feature');
  opt('-', 'no failed feature');
  data.features.forEach(function (f) {
    opt(f.letter, f.letter + ' \u2014 ' + f.description + ' (' + (nFailed[f.letter] || 0) + ')');
  });
  sel.addEventListener('change', function () { featureSel = sel.value; applyFilters(); });

  if (data.days.length) {
    $('rg-days').hidden = false;
    data.days.forEach(function (d) {
      var g = dayGroups[d.day];
      var text = 'day ' + d.day + (d.n_ramps !== null ? ': ' + d.n_ramps + ' ramps' : '') +
                 (d.length_m !== null ? ', ' + (d.length_m / 1000).toFixed(1) + ' km' : '') +
                 (d.duration_min !== null ? ', ' + Math.round(d.duration_min) + ' min' : '');
      var box = checkbox($('rg-days'), text, true, function (on) {
        if (on) { map.addLayer(g.group); } else { map.removeLayer(g.group); }
      }, swatch(d.colour, 'line'));
      box.dataset.day = d.day;
    });
  }

  checkbox($('rg-layers'), 'tile footprints', true, function (on) {
    if (on) { map.addLayer(tiles); } else { map.removeLayer(tiles); }
  }, swatch(null, 'tile'), data.tiles.features.length);
  if (data.meta.figures) {
    checkbox($('rg-layers'), 'point figures (zoom \u2265 ' + FIGURE_ZOOM + ')', true,
             function (on) { figuresOn = on; updateFigures(); });
  }
  if (basemap) {
    checkbox($('rg-layers'), 'OpenStreetMap (online)', true, function (on) {
      if (on) { map.addLayer(basemap); } else { map.removeLayer(basemap); }
    });
  }
  $('rg-foot').textContent = data.meta.file + ' \u00b7 ' + (data.meta.crs || '') + ' \u00b7 rules ' +
    data.meta.rules.join(', ') + (data.meta.visits ? ' \u00b7 visits ' + data.meta.visits : '') +
    ' \u00b7 rampgis ' + data.meta.version + ', ' + data.meta.generated_at;
  $('rg-toggle').addEventListener('click', function () {
    var p = $('panel');
    p.classList.toggle('collapsed');
    $('rg-toggle').innerHTML = p.classList.contains('collapsed') ? '+' : '&#8722;';
  });
  L.DomEvent.disableClickPropagation($('panel'));
  L.DomEvent.disableScrollPropagation($('panel'));

  // ------------------------------------------------------------------ start
  map.on('zoomend', swapGroups);
  map.on('moveend', updateFigures);
  if (data.bounds) {
    map.fitBounds(data.bounds, { padding: [20, 20], maxZoom: 19 });
  } else {
    map.setView([38.5449, -121.7405], 15);
  }
  entries.forEach(function (e) { outlines.addLayer(e.outline); dots.addLayer(e.dot); });
  swapGroups();
  applyFilters();

  function openPopup(id) {
    var e = byId[id];
    if (!e || !e.visible) { return false; }
    var layer = shown() === outlines ? e.outline : e.dot;
    layer.fire('click', { latlng: e.centre });
    return true;
  }

  window.rampgisMap = {
    map: map,
    data: data,
    ready: false,
    readyMs: null,
    errors: window.rampgisErrors || [],
    count: function () { return shown().getLayers().length; },
    total: function () { return entries.length; },
    visibleIds: function () {
      return entries.filter(function (e) { return e.visible; })
        .map(function (e) { return e.props.id; });
    },
    openPopup: openPopup,
    popupText: function () {
      var el = document.querySelector('.leaflet-popup-content');
      return el ? el.textContent : '';
    },
    setStatus: function (status, on) { statusOn[status] = Boolean(on); applyFilters(); },
    setFeature: function (letter) { featureSel = letter || ''; sel.value = featureSel; applyFilters(); },
    routeCount: function () {
      return routeLines.filter(function (l) { return map.hasLayer(l); }).length;
    },
    visitCount: function () {
      return visitDots.filter(function (l) { return map.hasLayer(l); }).length;
    },
    days: function () { return data.days.map(function (d) { return d.day; }); }
  };
  window.rampgisMap.readyMs = performance.now();
  window.rampgisMap.ready = true;
  document.body.setAttribute('data-ready', '1');
}());
