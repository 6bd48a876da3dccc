// Drives Foxglove Studio 1.48 (the open-source app: studio-base's built bundle, from npm) in headless
// Chromium on an sm-drake log or live run, and records what it shows. The judging is the caller's
// (tests/test_foxglove_app.py); this script only waits for the app and takes the pictures.
//
//   node studio.mjs --layout L.json --out DIR --log RUN.mcap [--seek 0.5]... [--time 0.5]
//                   [--layout-after-load] [--no-plots]
//       opens the log with the remote-file data source, the page at
//       /?ds=remote-file&ds.url=<the log>&layoutId=sm-drake[&time=<--time, s>]; views "open",
//       then one view per --seek, a click on the timeline at that fraction of it. With
//       --layout-after-load the page opens with an empty layout, and the layout is selected in
//       the Layouts sidebar once the log is loaded, as after "Layouts, Import from file" (with the
//       layout in the URL, Studio 1.48 makes its 3D panel anew once the log is loaded, and the
//       new one misses the first messages more often than not: the robot sent at t = 0 is not
//       drawn). --no-plots: the plots are not waited for.
//   node studio.mjs --layout L.json --out DIR --live ws://127.0.0.1:8765
//       loads the app and joins the live run (the Foxglove WebSocket data source) when it reads a
//       line "join" on stdin; views "live" when it reads "end" (the run is over, the view stays).
//   node studio.mjs --serve --layout L.json --log RUN.mcap
//       only serves the page: prints its URL, for a browser of yours.
//
// Prints one JSON object a line: {"event": "browser", "pid"} as soon as the browser runs,
// {"event": "ready"} once the app's bundle is loaded, {"event": "view", ...} per view and
// {"event": "done", ...} with the page's errors and WebSocket handshakes; on an error
// {"event": "error", "message"} and exit status 1. A view waits (at most --timeout s) until the 3D
// panel stops changing and every plot has drawn its series once (Studio 1.48 redraws its plots all
// the time and a screenshot may catch one blank): "png" is the page then, "plots" the screenshot in
// which each plot drew the most.

import fs from "node:fs";
import http from "node:http";
import path from "node:path";
import readline from "node:readline";
import { fileURLToPath } from "node:url";
import { parseArgs } from "node:util";

import puppeteer from "puppeteer-core";

const HERE = path.dirname(fileURLToPath(import.meta.url));
const MODULES = path.join(HERE, "node_modules");
const ASSETS = path.join(MODULES, "@foxglove/studio-base/assets");
const POLL_MS = 300;
const SETTLED_POLLS = 3; // the 3D panel unchanged over this many polls in a row
const SERIES_PIXELS = 20; // a plot has drawn its series: this many pixels of colour
const CHROMA = 64; // of 255: a pixel of colour, not a grey

const { values: args } = parseArgs({
  options: {
    layout: { type: "string" },
    log: { type: "string" },
    live: { type: "string" },
    out: { type: "string" },
    seek: { type: "string", multiple: true, default: [] },
    time: { type: "string" },
    "layout-after-load": { type: "boolean", default: false },
    "no-plots": { type: "boolean", default: false },
    serve: { type: "boolean", default: false },
    timeout: { type: "string", default: "60" },
    chrome: { type: "string", default: process.env.CHROME ?? "/usr/bin/chromium" },
    width: { type: "string", default: "1440" },
    height: { type: "string", default: "900" },
  },
});

const STARTED = Date.now();

function emit(event) {
  process.stdout.write(`${JSON.stringify({ ...event, at_ms: Date.now() - STARTED })}\n`);
}

const sleep = (ms) => new Promise((resolve) => setTimeout(resolve, ms));

// --- The server: the page, the app's assets, React's UMD builds, the layout and the log (with HTTP
// Range requests: the remote-file data source reads the MCAP's summary and chunks by range).

const TYPES = { ".js": "text/javascript", ".html": "text/html", ".json": "application/json", ".wasm": "application/wasm" };

function route(pathname) {
  const files = {
    "/": path.join(HERE, "index.html"),
    "/host.js": path.join(HERE, "host.js"),
    "/react.js": path.join(MODULES, "react/umd/react.production.min.js"),
    "/react-dom.js": path.join(MODULES, "react-dom/umd/react-dom.production.min.js"),
    "/layout.json": args.layout,
    "/log.mcap": args.log,
  };
  if (pathname in files) return files[pathname];
  if (pathname.startsWith("/assets/")) return path.join(ASSETS, path.basename(pathname));
  return undefined;
}

// The app's scripts end with their source maps, inline: 100 of their 170 MB, for a debugger only.
// They are served without.
const scripts = new Map();
function script(file) {
  if (!scripts.has(file)) {
    const text = fs.readFileSync(file);
    const map = text.lastIndexOf("\n//# sourceMappingURL=data:");
    scripts.set(file, map < 0 ? text : text.subarray(0, map + 1));
  }
  return scripts.get(file);
}

function serve(request, response) {
  const file = route(new URL(request.url, "http://host").pathname);
  if (file === undefined || !fs.existsSync(file)) {
    response.writeHead(404).end();
    return;
  }
  if (file.startsWith(ASSETS) && file.endsWith(".js")) {
    const body = script(file);
    response.writeHead(200, { "Content-Type": TYPES[".js"], "Content-Length": body.length });
    response.end(request.method === "HEAD" ? undefined : body);
    return;
  }
  const size = fs.statSync(file).size;
  const headers = { "Content-Type": TYPES[path.extname(file)] ?? "application/octet-stream", "Accept-Ranges": "bytes" };
  const range = /^bytes=(\d+)-(\d*)$/.exec(request.headers.range ?? "");
  let [start, end] = [0, size - 1];
  if (range) {
    start = Number(range[1]);
    end = range[2] ? Math.min(Number(range[2]), size - 1) : size - 1;
    headers["Content-Range"] = `bytes ${start}-${end}/${size}`;
  }
  headers["Content-Length"] = Math.max(0, end - start + 1);
  response.writeHead(range ? 206 : 200, headers);
  if (request.method === "HEAD" || end < start) response.end();
  else fs.createReadStream(file, { start, end }).pipe(response);
}

function listen(server) {
  return new Promise((resolve, reject) => {
    server.once("error", reject);
    server.listen(0, "127.0.0.1", () => resolve(server.address().port));
  });
}

function pageQuery(origin) {
  const layout = args["layout-after-load"] ? "empty" : "sm-drake";
  const source = args.live
    ? `ds=foxglove-websocket&ds.url=${encodeURIComponent(args.live)}`
    : `ds=remote-file&ds.url=${encodeURIComponent(`${origin}/log.mcap`)}`;
  return `${source}&layoutId=${layout}${args.time === undefined ? "" : `&time=${rfc3339(args.time)}`}`;
}

// A log time in seconds (as the log's nanoseconds over 1e9) as the time= parameter wants it.
function rfc3339(seconds) {
  const [whole, fraction = ""] = seconds.split(".");
  const date = new Date(Number(whole) * 1000).toISOString().replace(/\.\d+Z$/, "");
  return `${date}.${fraction.padEnd(9, "0").slice(0, 9)}Z`;
}

// --- What the page shows.

// From the DOM: the playback time, whether the timeline is loading, and per panel (by its id in the
// layout) its title, box, largest canvas and, for a plot, its series' colours (the legend's boxes).
function describePage() {
  const box = (el) => {
    const r = el.getBoundingClientRect();
    return { x: r.left, y: r.top, width: r.width, height: r.height };
  };
  const prefix = "panel-mouseenter-container ";
  const panels = [...document.querySelectorAll(`[data-testid^="${prefix}"]`)].map((el) => {
    const canvases = [...el.querySelectorAll("canvas")].map(box);
    canvases.sort((a, b) => b.width * b.height - a.width * a.height);
    return {
      id: el.dataset.testid.slice(prefix.length),
      title: el.querySelector('[data-testid="mosaic-drag-handle"]')?.innerText.trim() ?? "",
      box: box(el),
      canvas: canvases[0] ?? null,
      colors: [...el.querySelectorAll(".MuiCheckbox-root")].map((c) => getComputedStyle(c).color),
    };
  });
  const ranges = [...document.querySelectorAll('[class*="ProgressPlot-range"]')].map((r) => r.getAttribute("style"));
  return {
    time: document.querySelector('[data-testid="PlaybackTime-text"] input')?.value || null,
    loading: document.querySelector('[class*="ProgressPlot-loadingIndicator"]') !== null,
    ranges,
    panels,
    text: document.body.innerText.slice(0, 3000),
    errors: self.smDrakeErrors ?? [],
  };
}

// Pixels of colour in each plot's canvas in a screenshot (PNG, base64), counted in the page. Studio
// draws a plot's axes, grid, labels and time cursor in greys, its series in the colours of its
// palette (darker than the legend's boxes, in the light theme): a pixel whose channels differ by
// CHROMA or more is a series'.
async function seriesPixels(page, png, boxes) {
  return page.evaluate(
    async (png, boxes, chroma) => {
      const bitmap = await createImageBitmap(await (await fetch(`data:image/png;base64,${png}`)).blob());
      const canvas = new OffscreenCanvas(bitmap.width, bitmap.height);
      const context = canvas.getContext("2d");
      context.drawImage(bitmap, 0, 0);
      return boxes.map((box) => {
        const [x, y, w, h] = [box.x, box.y, box.width, box.height].map(Math.round);
        if (w <= 0 || h <= 0) return 0;
        const data = context.getImageData(x, y, w, h).data;
        let count = 0;
        for (let i = 0; i < data.length; i += 4) {
          const [r, g, b] = [data[i], data[i + 1], data[i + 2]];
          if (Math.max(r, g, b) - Math.min(r, g, b) >= chroma) count += 1;
        }
        return count;
      });
    },
    png,
    boxes,
    CHROMA,
  );
}

// --- Waiting.

// Polls until `ready()` holds, the timeline is not loading and the 3D panels' pixels (all panels'
// pixels if there is none) and the timeline's loaded ranges have stayed the same SETTLED_POLLS
// polls in a row. The plots are left out: Studio 1.48 redraws them all the time.
async function settle(page, ready, deadline) {
  const t0 = Date.now();
  let last = null;
  let same = 0;
  while (Date.now() < deadline) {
    const state = await page.evaluate(describePage);
    if (!state.loading && (await ready(state))) {
      const scene = state.panels.filter((p) => p.id.startsWith("3D!"));
      const shots = [JSON.stringify(state.ranges)];
      for (const { box } of scene.length ? scene : state.panels) {
        shots.push(await page.screenshot({ clip: box, encoding: "base64" }));
      }
      const key = shots.join("|");
      same = key === last ? same + 1 : 0;
      last = key;
      if (same >= SETTLED_POLLS - 1) return { settled: true, waited_ms: Date.now() - t0 };
    } else {
      same = 0;
      last = null;
    }
    await sleep(POLL_MS);
  }
  return { settled: false, waited_ms: Date.now() - t0 };
}

// Screenshots the page until every plot has drawn SERIES_PIXELS of colour in one of them; keeps,
// per plot, the screenshot in which it drew the most.
async function samplePlots(page, name, deadline) {
  const { panels } = await page.evaluate(describePage);
  const plots = panels.filter((p) => p.id.startsWith("Plot!") && p.canvas !== null);
  const best = Object.fromEntries(plots.map((p) => [p.id, { png: null, pixels: -1, canvas: p.canvas }]));
  const t0 = Date.now();
  let sample = 0;
  do {
    const png = await page.screenshot({ encoding: "base64" });
    const counts = await seriesPixels(page, png, plots.map((p) => p.canvas));
    let file = null;
    plots.forEach((plot, i) => {
      if (counts[i] <= best[plot.id].pixels) return;
      file ??= path.join(args.out, `${name}.plots${sample}.png`);
      best[plot.id].png = file;
      best[plot.id].pixels = counts[i];
    });
    if (file) fs.writeFileSync(file, Buffer.from(png, "base64"));
    sample += 1;
    if (Object.values(best).every((b) => b.pixels >= SERIES_PIXELS)) break;
    await sleep(POLL_MS);
  } while (Date.now() < deadline);
  return { plots: best, plots_drawn: Object.values(best).every((b) => b.pixels >= SERIES_PIXELS), plots_ms: Date.now() - t0 };
}

// The mouse where it hovers over nothing: no tooltip, no cursor line in the plots.
async function park(page) {
  await page.mouse.move(1, page.viewport().height - 1);
}

async function view(page, name, wait, timeoutMs) {
  const png = path.join(args.out, `${name}.png`);
  await page.screenshot({ path: png });
  const state = await page.evaluate(describePage);
  const plots = args["no-plots"] || args.live ? {} : await samplePlots(page, name, Date.now() + timeoutMs);
  emit({ event: "view", name, png, ...wait, ...state, ...plots });
}

// The app shows the log in the layout: a playback time and a canvas in every panel.
const shown = (state) => state.time !== null && state.panels.length > 0 && state.panels.every((p) => p.canvas !== null);

// Selects a layout in the Layouts sidebar, as a user does after importing one, and goes back to
// the data source sidebar.
async function selectLayout(page, name, timeoutMs) {
  await page.click('[data-sidebar-key="layouts"]');
  const row = await page.waitForFunction(
    (wanted) => [...document.querySelectorAll('[data-testid="layout-list-item"]')].find((el) => el.innerText.trim() === wanted),
    { timeout: timeoutMs },
    name,
  );
  await row.click();
  await page.click('[data-sidebar-key="connection"]');
}

async function seek(page, fraction, timeoutMs) {
  const slider = await page.$('[class*="Slider-root"]');
  if (slider === null) throw new Error("no timeline in the page");
  const bar = await slider.boundingBox();
  const before = (await page.evaluate(describePage)).time;
  await page.mouse.click(bar.x + fraction * bar.width, bar.y + bar.height / 2);
  await park(page);
  return settle(page, (state) => shown(state) && state.time !== before, Date.now() + timeoutMs);
}

function stdinLines() {
  const queue = [];
  const waiting = [];
  readline.createInterface({ input: process.stdin }).on("line", (line) => {
    const next = waiting.shift();
    if (next) next(line.trim());
    else queue.push(line.trim());
  });
  return () => (queue.length ? Promise.resolve(queue.shift()) : new Promise((resolve) => waiting.push(resolve)));
}

// The WebSocket handshakes the page and its workers make (Chromium's DevTools protocol; Studio's
// WebSocket data source connects from a worker): the subprotocols asked for, the server's answer
// and the subprotocol it agreed to, if any.
function watchWebSockets(page) {
  const sockets = [];
  const watch = async (cdp) => {
    const byId = new Map();
    const socket = (requestId) => byId.get(requestId) ?? {};
    cdp.on("Network.webSocketCreated", ({ requestId, url }) => {
      const entry = { url, asked: null, status: null, protocol: null, frames_received: 0, error: null };
      byId.set(requestId, entry);
      sockets.push(entry);
    });
    const header = (headers, name) => Object.entries(headers).find(([k]) => k.toLowerCase() === name)?.[1] ?? null;
    cdp.on("Network.webSocketWillSendHandshakeRequest", ({ requestId, request }) => {
      socket(requestId).asked = header(request.headers, "sec-websocket-protocol");
    });
    cdp.on("Network.webSocketHandshakeResponseReceived", ({ requestId, response }) => {
      Object.assign(socket(requestId), { status: response.status, protocol: header(response.headers, "sec-websocket-protocol") });
    });
    cdp.on("Network.webSocketFrameReceived", ({ requestId }) => {
      if (byId.has(requestId)) byId.get(requestId).frames_received += 1;
    });
    cdp.on("Network.webSocketFrameError", ({ requestId, errorMessage }) => {
      socket(requestId).error = errorMessage;
    });
    await cdp.send("Network.enable").catch(() => {});
  };
  page.on("workercreated", (worker) => void watch(worker.client));
  return { ready: page.createCDPSession().then(watch), sockets: () => sockets };
}

async function main() {
  if (!args.layout || !(args.out || args.serve) || !(args.log || args.live)) {
    throw new Error("usage: node studio.mjs --layout L.json (--out DIR | --serve) (--log RUN.mcap [--seek F]... | --live WS_URL)");
  }
  const timeoutMs = Number(args.timeout) * 1000;
  const server = http.createServer(serve);
  const origin = `http://127.0.0.1:${await listen(server)}`;
  if (args.serve) {
    emit({ event: "serving", url: `${origin}/?${pageQuery(origin)}` });
    return new Promise(() => {}); // until stopped
  }
  args.out = path.resolve(args.out);
  fs.mkdirSync(args.out, { recursive: true });
  const [width, height] = [Number(args.width), Number(args.height)];
  const browser = await puppeteer.launch({
    executablePath: args.chrome,
    headless: true,
    protocolTimeout: timeoutMs + 60000,
    args: [
      "--no-sandbox",
      "--use-gl=angle",
      "--use-angle=swiftshader",
      "--enable-unsafe-swiftshader",
      "--disable-background-networking",
      "--disable-component-update",
      "--no-first-run",
      "--disable-sync",
      `--window-size=${width},${height}`,
    ],
  });
  try {
    emit({ event: "browser", pid: browser.process()?.pid ?? null });
    const page = await browser.newPage();
    await page.setViewport({ width, height });
    const problems = { page_errors: [], console_errors: [] };
    page.on("pageerror", (error) => problems.page_errors.push(String(error).slice(0, 500)));
    page.on("console", (message) => {
      if (message.type() === "error") problems.console_errors.push(message.text().slice(0, 500));
    });
    const websockets = watchWebSockets(page);
    await websockets.ready;
    const mount = args.live ? "later" : "now";
    await page.goto(`${origin}/?${pageQuery(origin)}&mount=${mount}`, { waitUntil: "load", timeout: timeoutMs });
    emit({ event: "ready", url: page.url() });
    await park(page);

    if (args.live) {
      const next = stdinLines();
      while ((await next()) !== "join");
      await page.evaluate(() => self.smDrakeMount());
      while ((await next()) !== "end");
      const drawn = (state) => state.panels.length > 0 && state.panels.every((p) => p.canvas !== null);
      await view(page, "live", await settle(page, drawn, Date.now() + timeoutMs), timeoutMs);
    } else {
      if (args["layout-after-load"]) {
        const loaded = await settle(page, (state) => state.time !== null, Date.now() + timeoutMs);
        if (!loaded.settled) throw new Error(`the app did not load the log in ${args.timeout} s`);
        await selectLayout(page, "sm-drake", timeoutMs);
        await park(page);
      }
      await view(page, "open", await settle(page, shown, Date.now() + timeoutMs), timeoutMs);
      for (const [i, fraction] of args.seek.entries()) {
        await view(page, `seek${i + 1}`, await seek(page, Number(fraction), timeoutMs), timeoutMs);
      }
    }
    emit({ event: "done", ...problems, websockets: websockets.sockets() });
  } finally {
    await browser.close().catch(() => {});
    server.close();
  }
}

// Stopped by its caller at any time: puppeteer kills the browser on the way out.
for (const signal of ["SIGTERM", "SIGINT", "SIGHUP"]) process.on(signal, () => process.exit(143));

main().then(
  () => process.exit(0),
  (error) => {
    emit({ event: "error", message: String(error?.stack ?? error) });
    process.exit(1);
  },
);
