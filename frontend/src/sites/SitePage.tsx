import { useMutation, useQuery, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useId, useMemo, useState } from "react";
import { Link, useParams } from "react-router-dom";

import { fieldMessages, messageFor } from "../api/errors";
import { meQuery } from "../auth/queries";
import { canOperate } from "../auth/roles";
import { formatUtc, parseUtc } from "../format/quantity";
import { ErrorMessage, Loading } from "../layout/ErrorMessage";
import { NumberField } from "../layout/FormFields";
import { SaveError } from "../layout/SaveError";
import { TextField } from "../layout/TextField";
import { Plot, type PlotData, type PlotLayout } from "../plot/Plot";
import { formatCoordinates, formatOptional } from "./format";
import { addSurveyMutation, type SiteDetail, siteKeys, siteQuery, type SiteSurvey, updateSiteMutation } from "./queries";
import { SiteFields } from "./SiteFields";
import {
  emptySurveyForm,
  isUnchanged,
  siteFormOf,
  type SiteFormValues,
  sitePatchBody,
  surveyCreateBody,
  type SurveyFormValues,
  surveyPoints,
  singleTimeRange,
} from "./siteForm";

export function SitePage() {
  const id = Number(useParams().siteId);
  const site = useQuery(siteQuery(id));
  const me = useQuery(meQuery());
  const operator = canOperate(me.data?.role);

  if (site.isPending) return <Loading what="the site" />;
  if (site.error) return <ErrorMessage error={site.error} title="Could not load the site" />;
  const data = site.data;

  return (
    <>
      <p className="breadcrumb">
        <Link to="/sites">Sites</Link>
      </p>
      <h1>{data.name}</h1>
      <dl className="facts">
        <dt>Location</dt>
        <dd>{data.location || "—"}</dd>
        <dt>Coordinates</dt>
        <dd>{formatCoordinates(data)}</dd>
        {data.description && (
          <>
            <dt>Description</dt>
            <dd>{data.description}</dd>
          </>
        )}
      </dl>
      <AmbientInForce site={data} />
      <SurveyHistory surveys={data.surveys} />
      {operator && <SurveyForm siteId={data.id} />}
      {/* keyed by version: a reload (or a save) starts the form from the site as it is now */}
      {operator && <SiteEditForm key={data.version} site={data} />}
    </>
  );
}

/** The newest value of each quantity (they may come from different surveys). */
function AmbientInForce({ site }: { site: SiteDetail }) {
  const a = site.ambient;
  return (
    <section aria-labelledby="ambient-heading" className="card">
      <h2 id="ambient-heading">Ambient field in force</h2>
      {!a ? (
        <p>No survey yet: add one below, or run an ambient survey on a coil system at this site.</p>
      ) : (
        <dl className="facts">
          <dt>Total field |B|</dt>
          <dd>{formatOptional(a.magnitude_nt, "nT", 1)}</dd>
          <dt>Inclination I</dt>
          <dd>{formatOptional(a.inclination_deg, "°", 3)}</dd>
          <dt>Declination D</dt>
          <dd>{formatOptional(a.declination_deg, "°", 3)}</dd>
          <dt>Noise peak-to-peak</dt>
          <dd>{formatOptional(a.noise_peak_to_peak_nt, "nT", 2)}</dd>
          <dt>Surveyed</dt>
          <dd>{formatUtc(a.measured_at)}</dd>
        </dl>
      )}
    </section>
  );
}

const SOURCE_NOTE = "● entered, ◆ from an ambient-survey run";

function SurveyHistory({ surveys }: { surveys: SiteSurvey[] }) {
  const headingId = useId();
  const data = useMemo<PlotData[]>(() => {
    const magnitude = surveyPoints(surveys, "magnitude_nt");
    const noise = surveyPoints(surveys, "noise_peak_to_peak_nt");
    return [
      {
        type: "scatter",
        mode: "lines+markers",
        x: magnitude.time_utc,
        y: magnitude.value,
        text: magnitude.source,
        marker: { symbol: magnitude.symbol, size: 9, color: "#1f5fa8" },
        line: { color: "#1f5fa8" },
        name: "|B| (nT)",
        hovertemplate: "%{x|%Y-%m-%d %H:%M} UTC: |B| %{y:.1f} nT (%{text})<extra></extra>",
      },
      {
        type: "scatter",
        mode: "lines+markers",
        x: noise.time_utc,
        y: noise.value,
        text: noise.source,
        yaxis: "y2",
        marker: { symbol: noise.symbol, size: 9, color: "#c26a00" },
        line: { color: "#c26a00", dash: "dot" },
        name: "noise p-p (nT)",
        hovertemplate: "%{x|%Y-%m-%d %H:%M} UTC: noise %{y:.2f} nT p-p (%{text})<extra></extra>",
      },
    ];
  }, [surveys]);
  const range = useMemo(() => singleTimeRange(surveys.map((s) => parseUtc(s.measured_at))), [surveys]);
  const layout = useMemo<PlotLayout>(
    () => ({
      margin: { l: 80, r: 80, t: 16, b: 56 },
      showlegend: true,
      legend: { orientation: "h", y: -0.25 },
      xaxis: { type: "date", title: { text: "Measured (UTC)" }, ...(range ? { range } : {}) },
      yaxis: { title: { text: "Total field |B| (nT)" }, exponentformat: "none", tickformat: ".1f" },
      yaxis2: { title: { text: "Noise peak-to-peak (nT)" }, overlaying: "y", side: "right", rangemode: "tozero" },
    }),
    [range],
  );

  return (
    <section aria-labelledby={headingId} className="card">
      <h2 id={headingId}>Survey history</h2>
      {surveys.length === 0 ? (
        <p className="muted">No surveys yet.</p>
      ) : (
        <>
          <figure className="figure" aria-label="Surveys over time">
            <Plot data={data} layout={layout} height={320}
                  label="Total field and noise peak-to-peak of the site's surveys against UTC time" />
            <figcaption>Total field (left axis) and noise peak-to-peak (right axis); {SOURCE_NOTE}.</figcaption>
          </figure>
          <table>
            <caption className="visually-hidden">Surveys, newest first</caption>
            <thead>
              <tr>
                <th scope="col">Measured (UTC)</th>
                <th scope="col" className="num">|B| (nT)</th>
                <th scope="col" className="num">I (°)</th>
                <th scope="col" className="num">D (°)</th>
                <th scope="col" className="num">Noise p-p (nT)</th>
                <th scope="col">Source</th>
                <th scope="col">Note</th>
              </tr>
            </thead>
            <tbody>
              {surveys.map((s) => (
                <tr key={s.id}>
                  <td className="nowrap">{formatUtc(s.measured_at)}</td>
                  <td className="num">{formatOptional(s.magnitude_nt, "", 1)}</td>
                  <td className="num">{formatOptional(s.inclination_deg, "", 3)}</td>
                  <td className="num">{formatOptional(s.declination_deg, "", 3)}</td>
                  <td className="num">{formatOptional(s.noise_peak_to_peak_nt, "", 2)}</td>
                  <td>
                    {s.source === "run" && s.run_id !== null ? (
                      <Link to={`/runs/${s.run_id}`}>run {s.run_id}</Link>
                    ) : (
                      s.source
                    )}
                  </td>
                  <td>{s.note}</td>
                </tr>
              ))}
            </tbody>
          </table>
        </>
      )}
    </section>
  );
}

function SurveyForm({ siteId }: { siteId: number }) {
  const queryClient = useQueryClient();
  const [values, setValues] = useState<SurveyFormValues>(() => emptySurveyForm());
  const set = (patch: Partial<SurveyFormValues>) => setValues((old) => ({ ...old, ...patch }));
  const add = useMutation({
    ...addSurveyMutation(siteId),
    onSuccess: () => {
      void queryClient.invalidateQueries({ queryKey: siteKeys.all });
      setValues(emptySurveyForm());
    },
  });
  const messages = fieldMessages(add.error);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    add.mutate(surveyCreateBody(values));
  }

  return (
    <section aria-labelledby="survey-form-heading" className="card">
      <h2 id="survey-form-heading">Add a survey</h2>
      <form onSubmit={submit} noValidate className="form grid">
        <TextField id="survey-measured-at" label="Measured at (UTC)" type="datetime-local" step={1}
                   value={values.measuredAt} onChange={(measuredAt) => set({ measuredAt })}
                   error={messageFor(messages, "measured_at")}
                   hint="Date and time in UTC (not your local time), e.g. from the observatory's record." />
        <NumberField id="survey-magnitude" label="Total field |B| (nT)" unit="nT" min={0} value={values.magnitude}
                     onChange={(magnitude) => set({ magnitude })} error={messageFor(messages, "magnitude_nt")} />
        <NumberField id="survey-inclination" label="Inclination I (°)" unit="°" value={values.inclination}
                     onChange={(inclination) => set({ inclination })} error={messageFor(messages, "inclination_deg")}
                     hint="Positive downwards." />
        <NumberField id="survey-declination" label="Declination D (°)" unit="°" value={values.declination}
                     onChange={(declination) => set({ declination })} error={messageFor(messages, "declination_deg")}
                     hint="Positive east of north." />
        <NumberField id="survey-noise" label="Noise peak-to-peak (nT)" unit="nT" min={0} value={values.noise}
                     onChange={(noise) => set({ noise })} error={messageFor(messages, "noise_peak_to_peak_nt")}
                     hint="The largest 5-minute peak-to-peak of the ambient field." />
        <TextField id="survey-note" label="Note" value={values.note} onChange={(note) => set({ note })}
                   error={messageFor(messages, "note")} />
        <p className="hint span">Give at least one quantity; the ones left blank keep their value in force.</p>
        <div className="span">
          <ErrorMessage error={add.error} title="The survey was not added" />
          <button type="submit" disabled={add.isPending}>
            {add.isPending ? "Adding…" : "Add survey"}
          </button>
        </div>
      </form>
    </section>
  );
}

function SiteEditForm({ site }: { site: SiteDetail }) {
  const queryClient = useQueryClient();
  const [values, setValues] = useState<SiteFormValues>(() => siteFormOf(site));
  const update = useMutation({
    ...updateSiteMutation(site.id),
    onSuccess: () => void queryClient.invalidateQueries({ queryKey: siteKeys.all }),
  });
  const messages = fieldMessages(update.error);
  const body = sitePatchBody(values, site);

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    update.mutate(body);
  }

  /** After a 409: fetch the site as it is now; the form restarts from it (keyed by version). */
  function reload() {
    update.reset();
    void queryClient.invalidateQueries({ queryKey: siteKeys.detail(site.id) });
  }

  return (
    <section aria-labelledby="site-edit-heading" className="card">
      <h2 id="site-edit-heading">Edit the site</h2>
      <form onSubmit={submit} noValidate className="form grid">
        <SiteFields idPrefix="site-edit" values={values} set={(patch) => setValues((old) => ({ ...old, ...patch }))}
                    messages={messages} />
        <div className="span">
          <SaveError error={update.error} title="The site was not saved" onReload={reload} />
          <button type="submit" disabled={update.isPending || isUnchanged(body)}>
            {update.isPending ? "Saving…" : "Save changes"}
          </button>
        </div>
      </form>
    </section>
  );
}
