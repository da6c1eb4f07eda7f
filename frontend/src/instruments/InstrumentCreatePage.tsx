/**
 * Register an instrument: what it is, its calibration interval and due date, how the station
 * reaches it, and its accuracy specification. The server checks everything; its messages are
 * shown next to the fields they name.
 */
import { useMutation, useQueryClient } from "@tanstack/react-query";
import { type FormEvent, useState } from "react";
import { Link, useNavigate } from "react-router-dom";

import { fieldMessages, messageFor } from "../api/errors";
import { ErrorMessage } from "../layout/ErrorMessage";
import { FieldError, invalidProps } from "../layout/FormFields";
import { accuracyBody, type AccuracyRow } from "./accuracy";
import { INSTRUMENT_KINDS, type InstrumentKind, kindName } from "./calibration";
import { connectionBody, type ConnectionForm, newConnectionForm } from "./connection";
import { plainMessage } from "./formErrors";
import { AccuracyFields, ConnectionFields, InputField } from "./InstrumentFields";
import { createInstrumentMutation, type InstrumentCreate, instrumentKeys } from "./queries";

interface Values {
  kind: InstrumentKind;
  make: string;
  model: string;
  serial: string;
  interval: string;
  due: string;
  connection: ConnectionForm;
  accuracy: AccuracyRow[];
}

const initial: Values = {
  kind: "voltmeter",
  make: "",
  model: "",
  serial: "",
  interval: "365",
  due: "",
  connection: newConnectionForm(),
  accuracy: [],
};

export function instrumentBody(values: Values): InstrumentCreate {
  return {
    kind: values.kind,
    make: values.make.trim(),
    model: values.model.trim(),
    serial: values.serial.trim(),
    status: "active",
    calibration_interval_days: values.interval.trim() === "" ? null : Number(values.interval),
    calibration_due: values.due || null,
    connection: connectionBody(values.connection),
    accuracy: accuracyBody(values.accuracy),
  };
}

export function InstrumentCreatePage() {
  const navigate = useNavigate();
  const queryClient = useQueryClient();
  const [values, setValues] = useState<Values>(initial);
  const set = (patch: Partial<Values>) => setValues((old) => ({ ...old, ...patch }));
  const create = useMutation({
    ...createInstrumentMutation(),
    onSuccess: (instrument) => {
      void queryClient.invalidateQueries({ queryKey: instrumentKeys.all });
      navigate(`/instruments/${instrument.id}`);
    },
  });
  const messages = fieldMessages(create.error);
  const error = (field: string) => plainMessage(messageFor(messages, field));

  function submit(event: FormEvent<HTMLFormElement>) {
    event.preventDefault();
    create.mutate(instrumentBody(values));
  }

  return (
    <>
      <p className="breadcrumb">
        <Link to="/instruments">Instruments</Link>
      </p>
      <h1>Add an instrument</h1>
      <section aria-labelledby="new-instrument-heading" className="card">
        <h2 id="new-instrument-heading" className="visually-hidden">The instrument</h2>
        <form onSubmit={submit} noValidate className="form grid">
          <label htmlFor="instrument-kind">Kind</label>
          <div>
            <select id="instrument-kind" className="wide" value={values.kind}
                    onChange={(e) => set({ kind: e.target.value as InstrumentKind })}
                    {...invalidProps("instrument-kind", error("kind"))}>
              {INSTRUMENT_KINDS.map((k) => <option key={k} value={k}>{kindName[k]}</option>)}
            </select>
            <FieldError id="instrument-kind" message={error("kind")} />
          </div>
          <InputField id="instrument-make" label="Make" value={values.make} onChange={(make) => set({ make })}
                      error={error("make")} />
          <InputField id="instrument-model" label="Model" value={values.model} onChange={(model) => set({ model })}
                      error={error("model")} />
          <InputField id="instrument-serial" label="Serial number" value={values.serial}
                      onChange={(serial) => set({ serial })} error={error("serial")} />
          <InputField id="instrument-interval" label="Calibration interval (days)" type="number" unit="days"
                      value={values.interval} onChange={(interval) => set({ interval })}
                      hint="A certificate without a due date is due this many days after its calibration date."
                      error={error("calibration_interval_days")} />
          <InputField id="instrument-due" label="Calibration due" type="date" value={values.due}
                      onChange={(due) => set({ due })}
                      hint="The last day a run may use it; a certificate entered later sets it."
                      error={error("calibration_due")} />
          <ConnectionFields idPrefix="instrument-connection" value={values.connection}
                            onChange={(connection) => set({ connection })} messages={messages} />
          <AccuracyFields rows={values.accuracy} onChange={(accuracy) => set({ accuracy })} messages={messages} />
          <div className="span">
            <ErrorMessage error={create.error} title="The instrument was not added" />
            <button type="submit" disabled={create.isPending}>
              {create.isPending ? "Adding…" : "Add instrument"}
            </button>
          </div>
        </form>
      </section>
    </>
  );
}
