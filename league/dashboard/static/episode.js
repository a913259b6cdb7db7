// The episode page's script: fetches one episode from the JSON route its figure names
// (data-source) and draws it on the canvas step by step, with play / pause, a step slider and
// the outcome once the last step is shown. A refusal is worded by dashboard.js's refusal(),
// which every page loads before this file. Text goes in with textContent, never as HTML.
"use strict";

const STEP_MS = 100;  // per 0.2-s action: twice real time
const MIN_REACH_M = 70;  // half the width shown, at least: the attacker starts 60-65 m out
const HULL_M = 2.5;  // half a boat's length as drawn; never under HULL_PX
const HULL_PX = 6;
const SCALE_BAR_M = 10;
const INK = { defender: "#2166ac", attacker: "#b2182b", target: "#2e8b57", muted: "#5f6b7a" };

// A function drawing `episode` as it stands at a step, in metres with y up (as the simulator's
// plots are), zoomed out far enough to keep every boat in view for the whole episode.
function drawer(canvas, episode) {
  const context = canvas.getContext("2d");
  const defenders = episode.n_defenders;
  let reach = MIN_REACH_M;
  for (const row of episode.x.concat(episode.y)) {
    for (const value of row) reach = Math.max(reach, Math.abs(value) + 2 * HULL_M);
  }
  const scale = canvas.width / (2 * reach);
  const px = (x) => canvas.width / 2 + x * scale;
  const py = (y) => canvas.height / 2 - y * scale;

  function circle(x, y, radius) {
    context.beginPath();
    context.arc(px(x), py(y), radius * scale, 0, 2 * Math.PI);
  }

  function hull(x, y, heading, colour) {
    const length = Math.max(HULL_M * scale, HULL_PX);
    const corner = (angle, size) => [px(x) + size * Math.cos(angle), py(y) - size * Math.sin(angle)];
    context.beginPath();
    context.moveTo(...corner(heading, length));
    context.lineTo(...corner(heading + 2.5, 0.8 * length));
    context.lineTo(...corner(heading - 2.5, 0.8 * length));
    context.closePath();
    context.fillStyle = colour;
    context.fill();
  }

  return (step) => {
    context.clearRect(0, 0, canvas.width, canvas.height);
    circle(0, 0, episode.target_radius);
    context.fillStyle = "rgba(46, 139, 87, 0.18)";
    context.fill();
    context.strokeStyle = INK.target;
    context.lineWidth = 1.5;
    context.stroke();

    for (let boat = 0; boat <= defenders; boat++) {
      const colour = boat < defenders ? INK.defender : INK.attacker;
      context.beginPath();
      for (let past = 0; past <= step; past++) {
        context.lineTo(px(episode.x[past][boat]), py(episode.y[past][boat]));
      }
      context.strokeStyle = colour;
      context.globalAlpha = 0.45;
      context.lineWidth = 1.5;
      context.stroke();
      context.globalAlpha = 1;
      const [x, y] = [episode.x[step][boat], episode.y[step][boat]];
      if (boat < defenders) {
        circle(x, y, episode.capture_radius);
        context.setLineDash([4, 3]);
        context.lineWidth = 1;
        context.stroke();
        context.setLineDash([]);
      }
      hull(x, y, episode.heading[step][boat], colour);
    }

    const bar = SCALE_BAR_M * scale;
    context.fillStyle = context.strokeStyle = INK.muted;
    context.beginPath();
    context.moveTo(12, canvas.height - 14);
    context.lineTo(12 + bar, canvas.height - 14);
    context.lineWidth = 2;
    context.stroke();
    context.font = "12px system-ui, sans-serif";
    context.fillText(`${SCALE_BAR_M} m`, 12, canvas.height - 20);
  };
}

function outcomeText(episode) {
  const seconds = (episode.steps * episode.step_seconds).toFixed(1);
  const outcome = episode.outcome[0].toUpperCase() + episode.outcome.slice(1);
  const winner = episode.defenders_win ? "the defenders win" : "the attacker wins";
  return `${outcome} at step ${episode.steps} (${seconds} s, L = ${episode.agility.toFixed(2)}): ${winner}.`;
}

async function setUpEpisode() {
  const figure = document.getElementById("episode");
  if (figure === null) return;
  const play = document.getElementById("episode-play");
  const slider = document.getElementById("episode-step");
  const clock = document.getElementById("episode-clock");
  const outcome = document.getElementById("episode-outcome");

  let episode;
  try {
    const response = await fetch(figure.dataset.source);
    const answer = await response.json().catch(() => ({}));
    if (!response.ok) throw new Error(refusal(response.status, answer));
    episode = answer;
  } catch (error) {
    clock.textContent = "";
    const problem = document.getElementById("episode-error");
    problem.textContent = `Cannot play the episode. ${error.message}`;
    problem.hidden = false;
    return;
  }

  const draw = drawer(document.getElementById("episode-canvas"), episode);
  outcome.textContent = outcomeText(episode);
  outcome.classList.add(episode.defenders_win ? "defenders-win" : "attacker-wins");
  slider.max = episode.steps;
  slider.disabled = play.disabled = false;
  let step = 0;
  let timer = null;

  function label() {
    play.textContent = timer !== null ? "Pause" : step === episode.steps ? "Replay" : "Play";
  }

  function stop() {
    clearInterval(timer);
    timer = null;
    label();
  }

  function show(next) {
    step = next;
    slider.value = step;
    draw(step);
    clock.textContent = `step ${step} of ${episode.steps} · ${(step * episode.step_seconds).toFixed(1)} s`;
    outcome.hidden = step !== episode.steps;
    if (step === episode.steps) stop();
    else label();
  }

  function start() {
    if (step === episode.steps) show(0);
    timer = setInterval(() => show(step + 1), STEP_MS);
    label();
  }

  play.addEventListener("click", () => (timer === null ? start() : stop()));
  // Dragging the slider takes over from the animation.
  slider.addEventListener("input", () => {
    stop();
    show(Number(slider.value));
  });
  show(0);
  start();
}

document.addEventListener("DOMContentLoaded", setUpEpisode);
