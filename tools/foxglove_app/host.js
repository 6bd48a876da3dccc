// Mounts studio-base's App in the page, with its settings and layouts kept in memory: the layout the
// server gives at /layout.json, under the id and name "sm-drake", and an empty one, "empty" (open
// the page with ?layoutId=sm-drake or ?layoutId=empty). With ?mount=later the app waits for
// window.smDrakeMount(): the driver loads the 56 MB bundle first, then joins a live run when it wants.
"use strict";

function Layout(id, data) {
  return {
    id,
    name: id,
    permission: "CREATOR_WRITE",
    baseline: { data, savedAt: new Date().toISOString() },
    working: undefined,
    syncInfo: undefined,
  };
}

const EMPTY = { configById: {}, globalVariables: {}, userNodes: {}, playbackConfig: { speed: 1.0 } };

class Settings {
  constructor(values) {
    this.values = new Map(Object.entries(values));
    this.listeners = new Map();
  }
  get(key) {
    return this.values.get(key);
  }
  async set(key, value) {
    this.values.set(key, value);
    for (const listener of this.listeners.get(key) ?? []) listener(value);
  }
  addChangeListener(key, listener) {
    if (!this.listeners.has(key)) this.listeners.set(key, new Set());
    this.listeners.get(key).add(listener);
  }
  removeChangeListener(key, listener) {
    this.listeners.get(key)?.delete(listener);
  }
}

class Layouts {
  constructor(layouts) {
    this.byId = new Map(layouts.map((layout) => [layout.id, layout]));
  }
  async list() {
    return [...this.byId.values()];
  }
  async get(_namespace, id) {
    return this.byId.get(id);
  }
  async put(_namespace, layout) {
    this.byId.set(layout.id, layout);
    return layout;
  }
  async delete(_namespace, id) {
    this.byId.delete(id);
  }
  async importLayouts() {}
  async migrateUnnamespacedLayouts() {}
}

async function mount() {
  const studio = self;
  const data = await (await fetch("/layout.json")).json();
  // The panels' first-use tips would cover the 3D view.
  localStorage.setItem(
    "studio.profile-data",
    JSON.stringify({ onboarding: { settingsTooltipShownForPanelTypes: ["3D", "Plot"] } }),
  );
  await studio.initI18n();
  const settings = new Settings({
    "telemetry.telemetryEnabled": false,
    "telemetry.crashReportingEnabled": false,
    colorScheme: "light",
    "time.format": "SEC", // the playback time as seconds: the driver reads it
    "ui.open-dialog-startup": false,
    hideSignInPrompt: true,
  });
  const app = React.createElement(studio.App, {
    deepLinks: [location.href],
    appConfiguration: settings,
    dataSources: [new studio.RemoteDataSourceFactory(), new studio.FoxgloveWebSocketDataSourceFactory()],
    layoutStorage: new Layouts([Layout("sm-drake", data), Layout("empty", EMPTY)]),
    extensionLoaders: [],
    enableGlobalCss: true,
  });
  ReactDOM.render(app, document.getElementById("root"));
}

self.smDrakeErrors = [];
self.smDrakeMount = () =>
  mount().catch((error) => {
    self.smDrakeErrors.push(String(error?.stack ?? error));
  });
if (new URLSearchParams(location.search).get("mount") !== "later") self.smDrakeMount();
